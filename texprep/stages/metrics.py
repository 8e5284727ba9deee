"""Stage ``metrics``: distortion of UV set 0 (texprep.metrics.distortion), kept in the meta.

Measured on the current mesh with seams welded by its ``source_vertex`` map, which is what
``measure_layout`` does with the layout (so a later stage that moves vertices is measured as
it is); the file's own UVs ("as-is") weld by position, as the report measures them. ``file`` (a file-name template) also writes the numbers as JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from texprep.context import RunContext, template_fields
from texprep.errors import InputError
from texprep.plain import plain
from texprep.registry import register
from texprep.stages.checks import need_mesh, one_of
from texprep.types import Asset


@dataclass(frozen=True)
class MetricsOptions:
    """``file``: e.g. "{model}_{method}.metrics.json" (None: the metrics stay in the record).

    ``weld``: "source" welds seams by the mesh's source_vertex (as measure_layout does),
    "position" by bit-equal positions (as the report and best_projection measure a cell).
    ``overlap``: also the fraction of UV area covered twice (texprep.metrics.overlap).
    """

    file: str | None = None
    weld: str = "source"
    overlap: bool = False

    def __post_init__(self) -> None:
        one_of("weld", self.weld, ("source", "position"))
        if self.file is not None:
            template_fields(self.file)
            if not self.file.endswith(".json"):
                raise InputError(f"file must end in .json, got {self.file!r}")


def _outputs(options: MetricsOptions, ctx: RunContext) -> tuple[Path, ...]:
    return () if options.file is None else (ctx.output_path(options.file),)



@register("metrics", MetricsOptions, outputs=_outputs)
def metrics(asset: Asset | None, options: MetricsOptions, ctx: RunContext) -> Asset:
    """Measure UV distortion (stretch, angle, area, ...) of UV set 0."""
    from texprep.metrics.distortion import measure

    need_mesh(asset, "metrics")
    mesh = asset.mesh
    if mesh.uvs is None:
        raise InputError("metrics: the model has no UVs; put a uv stage before it", asset.meta.get("model"))
    bad = int((~np.isfinite(mesh.uvs)).any(axis=1).sum())
    if bad:
        raise InputError(f"{bad} vertices have NaN or infinite UVs", asset.meta.get("model") or mesh.name)
    # a projection's seams weld by its vertex map (as measure_layout does); the file's own UVs
    # weld by position (as the report measures "as-is")
    ids = None if asset.meta.get("method") == "as-is" or options.weld == "position" else mesh.source_vertex
    raw = dict(measure(mesh, texel_aspect=float(asset.meta.get("texel_aspect", 1.0)), position_ids=ids))
    if options.overlap:
        from texprep.metrics.overlap import uv_overlap

        raw["uv_overlap"] = uv_overlap(mesh.uvs, mesh.indices)
    result = plain(raw)
    meta: dict[str, Any] = {"metrics": result}
    if options.file is not None:
        from texprep.atomic import write_text

        path = ctx.output_path(options.file)
        doc = {"model": asset.meta.get("model"), "method": asset.meta.get("method"),
               "values": dict(ctx.values), "metrics": result, "faces": mesh.n_faces, "vertices": mesh.n_vertices,
               "seam_vertices": asset.meta.get("seam_vertices")}
        write_text(path, json.dumps(doc, indent=2, sort_keys=True) + "\n")
        meta["outputs"] = (*asset.meta.get("outputs", ()), str(path))
    return asset.replace(meta=meta)
