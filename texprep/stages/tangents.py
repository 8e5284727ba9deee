"""Stage ``tangents``: MikkTSpace tangents for UV set 0 (run it again after moving vertices)."""

from __future__ import annotations

from dataclasses import dataclass

from texprep.context import RunContext
from texprep.registry import register
from texprep.stages.checks import need_mesh
from texprep.types import Asset


@dataclass(frozen=True)
class TangentsOptions:
    """No options: glTF TANGENTs from the mesh's normals and UV set 0."""


@register("tangents", TangentsOptions)
def tangents(asset: Asset | None, options: TangentsOptions, ctx: RunContext) -> Asset:
    """Compute MikkTSpace tangents; vertices split where corners need different ones."""
    from texprep.geometry.tangents import compute_tangents_with_map

    need_mesh(asset, "tangents")
    mesh = asset.mesh
    # the per-vertex fields compute_tangents_with_map does not know follow its vertex map
    bare = mesh.replace(uvs1=None, source_vertex=None, tangents=None)
    out, tmap = compute_tangents_with_map(bare)
    before = mesh.source_vertex
    out = out.replace(
        uvs1=None if mesh.uvs1 is None else mesh.uvs1[tmap],
        source_vertex=tmap if before is None else before[tmap],
    )
    meta = {"source_vertex": out.source_vertex, "tangent_split_vertices": out.n_vertices - mesh.n_vertices}
    return asset.replace(mesh=out, meta=meta)
