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

SOURCES = ("asset", "written")


@dataclass(frozen=True)
class WebExportOptions(WebOptions):
    """WebOptions (docs/web.md) plus ``name``: a file-name template ending in .glb (None: the run's),
    and ``source``: "asset" gathers the asset, "written" optimizes the .glb the stage before wrote
    (``meta["glb"]``: bake.transfer's several materials are in its file, not in the Asset)."""

    name: str | None = None
    source: str = "asset"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.name is not None:
            template_fields(self.name)
            if not self.name.lower().endswith(".glb"):
                raise InputError(f"name must end in .glb, got {self.name!r}")
        if self.source not in SOURCES:
            raise InputError(f"source must be one of {', '.join(SOURCES)}, got {self.source!r}")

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
    from texprep.web.run import run_optimize, worker

    need_mesh(asset, "export.web")
    (path,) = _outputs(options, ctx)
    written = asset.meta.get("glb") if options.source == "written" else None
    if options.source == "written" and written is None:
        raise InputError("export.web with source = \"written\" needs a stage before it that wrote a .glb")
    check_output_file(path, "export.web", inputs=[written] if written else [], overwrite=ctx.overwrite)
    with worker(ctx.isolate, ctx.timeout) as child:  # meshoptimizer and the codecs in a child (docs/web.md)
        if written:
            from texprep.web.source import load_model

            model = load_model(Path(written))
        else:
            model = gather(asset, options.quantize)
        web, stats = run_optimize(child, model, options.web(), ctx.label or path.name)
    write_model(web, path, command="export.web")  # the stamp: texprep may replace it later, nothing else
    stats["bytes"] = path.stat().st_size
    if options.quantize and not written:
        stats["quantization"] = model.stats.get("quantization")
    meta = {"outputs": (*asset.meta.get("outputs", ()), str(path)), "glb": str(path), "web": stats}
    return asset.replace(meta=meta)
