"""Apply a UVLayout: build the split mesh its vertices and indices describe."""

from __future__ import annotations

import numpy as np

from texprep.types import Mesh, UVLayout


def apply_layout(mesh: Mesh, layout: UVLayout) -> Mesh:
    """The mesh re-indexed onto the layout's vertices, with its UVs.

    Positions and normals are copied through ``vmapping``; tangents are dropped because they
    depend on the UVs and must be recomputed.
    """
    vm = layout.vmapping
    if len(vm) and vm.max() >= mesh.n_vertices:
        raise ValueError(
            f"layout maps to source vertex {int(vm.max())}, mesh has {mesh.n_vertices}"
        )
    positions = mesh.positions[vm]
    normals = None if mesh.normals is None else mesh.normals[vm]
    for fresh in (positions, normals):  # new and ours alone: Mesh keeps them without a copy
        if fresh is not None:
            fresh.setflags(write=False)
    return Mesh(
        positions=positions,
        indices=layout.indices,
        normals=normals,
        uvs=layout.uv,
        tangents=None,
        name=mesh.name,
    )


def as_written(positions, uv):
    """Positions and UVs exactly as a .glb stores them and read_glb gives them back.

    gather writes float32 positions and float32 (u, 1 - v); a reader flips v back in float64.
    Measuring these (not the float64 layout) measures what the user gets.
    """
    pos = np.asarray(positions, np.float64).astype(np.float32).astype(np.float64)
    if uv is None:
        return pos, None
    uv = np.asarray(uv, np.float64)
    u = uv[:, 0].astype(np.float32).astype(np.float64)
    v = 1.0 - (1.0 - uv[:, 1]).astype(np.float32).astype(np.float64)
    return pos, np.column_stack([u, v])
