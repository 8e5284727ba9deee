"""Apply a UVLayout: build the split mesh its vertices and indices describe."""

from __future__ import annotations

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
    return Mesh(
        positions=mesh.positions[vm],
        indices=layout.indices,
        normals=None if mesh.normals is None else mesh.normals[vm],
        uvs=layout.uv,
        tangents=None,
        name=mesh.name,
    )
