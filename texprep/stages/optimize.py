"""Stage ``web.optimize``: a .glb/.gltf file rewritten web-ready as it is (every mesh, node and
material of the file kept), ``texprep optimize``'s one stage (texprep.web.run.optimize_file).

It starts a stage list (no mesh comes in or goes out: the file is the asset, as
``material.ingest`` with no model is the pack); ``export.web`` is the stage for an asset a
pipeline built. The summary (sizes, geometry and texture figures) goes into ``Asset.outputs.web``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import as_path
from texprep.stages.web import WebExportOptions
from texprep.types import Asset, Outputs


@dataclass(frozen=True)
class OptimizeOptions(WebExportOptions):
    """``path``: the .glb/.gltf to read (its .bin and images beside it); ``name`` (a .glb
    template, None: the run's) and the WebOptions as export.web takes them."""

    path: Path | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        as_path(self, "path")
        if self.path is None:
            raise InputError("path is required: the .glb or .gltf to optimize")


def _outputs(options: OptimizeOptions, ctx: RunContext) -> tuple[Path, ...]:
    path = ctx.output_path(options.name)
    if path.suffix.lower() != ".glb":
        raise InputError("output must be a .glb file", path)
    return (path,)


@register("web.optimize", OptimizeOptions, outputs=_outputs)
def web_optimize(asset: Asset | None, options: OptimizeOptions, ctx: RunContext) -> Asset:
    """Rewrite a glTF file web-ready (meshopt, quantization, WebP/AVIF, LODs), all of it kept."""
    from texprep.web.run import optimize_file

    if asset is not None:
        raise InputError("web.optimize reads its own file and starts the stage list; use export.web after other stages")
    (out,) = _outputs(options, ctx)
    stats = optimize_file(options.path, out, options.web(), overwrite=ctx.overwrite,  # checks `out` where it writes
                          isolate=ctx.isolate, timeout=ctx.timeout)
    return Asset(mesh=None, outputs=Outputs().wrote(out, glb=True, web=stats))
