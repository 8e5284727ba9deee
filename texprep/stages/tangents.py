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
    out, tmap = compute_tangents_with_map(mesh)  # uvs1 and source_vertex follow its vertex map
    if mesh.source_vertex is None:  # then the map itself says which vertex each copies
        out = out.replace(source_vertex=tmap)
    return asset.replace(mesh=out)
