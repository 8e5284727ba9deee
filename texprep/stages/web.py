"""Stage ``export.web``: write the asset as a web-ready .glb (texprep.web: meshopt, WebP/AVIF, LODs)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from texprep.context import RunContext, template_fields
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import need_mesh
from texprep.types import Asset
from texprep.web.options import WebOptions


@dataclass(frozen=True)
class WebExportOptions(WebOptions):
    """WebOptions (docs/web.md) plus ``name``: a file-name template ending in .glb (None: the run's)."""

    name: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.name is not None:
            template_fields(self.name)
            if not self.name.lower().endswith(".glb"):
                raise InputError(f"name must end in .glb, got {self.name!r}")

    def web(self) -> WebOptions:
        return WebOptions(**{f.name: getattr(self, f.name) for f in dataclasses.fields(WebOptions)})


def _outputs(options: WebExportOptions, ctx: RunContext) -> tuple[Path, ...]:
    path = ctx.output_path(options.name)
    if path.suffix.lower() != ".glb":
        raise InputError(f"output name template {options.name or ctx.name_template!r} must end in .glb")
    return (path,)


@register("export.web", WebExportOptions, outputs=_outputs)
def export_web(asset: Asset | None, options: WebExportOptions, ctx: RunContext) -> Asset:
    """Gather the asset (quantized as texprep measures it), optimize it for the web and write it."""
    from texprep.gltf import gather, write_model
    from texprep.ownership import check_output_file
    from texprep.web.run import optimize

    need_mesh(asset, "export.web")
    (path,) = _outputs(options, ctx)
    check_output_file(path, "export.web", overwrite=ctx.overwrite)
    model = gather(asset, options.quantize)
    web, stats = optimize(model, options.web())
    write_model(web, path, command="export.web")  # the stamp: texprep may replace it later, nothing else
    if options.quantize:
        stats["quantization"] = model.stats.get("quantization")
    meta = {"outputs": (*asset.meta.get("outputs", ()), str(path)), "glb": str(path), "web": stats}
    return asset.replace(meta=meta)
