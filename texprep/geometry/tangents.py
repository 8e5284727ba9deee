"""Per-vertex MikkTSpace tangents in glTF's convention (vectorised port; see docs/tangents.md).

``corner_tangents`` returns exactly what the reference (mikktspace.c, as the npm package
``mikktspace`` runs it) returns per corner. ``compute_tangents`` turns that into glTF TANGENTs:
w = -w_mikk because glTF's v axis points down, and a vertex is split where its corners disagree.
"""

from __future__ import annotations

import numpy as np

from texprep.errors import InputError
from texprep.geometry._mikk_core import mikk_corners
from texprep.types import Mesh

SPLIT_ANGLE_DEG = 1e-3  # corners of one vertex closer than this share it


def corner_tangents(positions, normals, uvs_gltf, indices) -> np.ndarray:
    """MikkTSpace tangent per corner (F, 3, 4), uvs with glTF's top-left origin, raw w."""
    return mikk_corners(positions, normals, uvs_gltf, indices)[0]


def compute_tangents(mesh: Mesh) -> Mesh:
    """The mesh with glTF tangents, its vertices split where corners need different ones."""
    return compute_tangents_with_map(mesh)[0]


def compute_tangents_with_map(mesh: Mesh) -> tuple[Mesh, np.ndarray]:
    """Like compute_tangents, plus vmapping: new vertex i copies old vertex vmapping[i]."""
    if mesh.normals is None or mesh.uvs is None:
        missing = " and ".join(k for k in ("normals", "uvs") if getattr(mesh, k) is None)
        raise InputError(f"mesh '{mesh.name}' has no {missing}: tangents need both")
    uv_gltf = np.column_stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]])
    tan, src = mikk_corners(mesh.positions, mesh.normals, uv_gltf, mesh.indices)
    # glTF's v points down, so its bitangent sign is MikkTSpace's flipped; the default tangent of
    # corners no group reached keeps w = -1, as MikkTSpace on bottom-left uvs (Blender) writes it
    tan[..., 3] = np.where(src >= 0, -tan[..., 3], tan[..., 3])
    corner_n = mesh.normals[mesh.indices]
    tan[..., :3] = _unit_tangent(tan[..., :3], corner_n)
    new_index, vmap = _split(mesh.indices, tan, src, mesh.n_vertices)
    tangents = np.full((len(vmap), 4), np.nan)
    tangents[new_index.ravel()] = tan.reshape(-1, 4)
    unused = np.isnan(tangents[:, 3])  # vertices no face uses get a placeholder
    tangents[unused, :3] = _unit_tangent(np.zeros((unused.sum(), 3)), mesh.normals[vmap][unused])
    tangents[unused, 3] = 1.0
    out = mesh.replace(
        positions=mesh.positions[vmap],
        normals=mesh.normals[vmap],
        uvs=mesh.uvs[vmap],
        indices=new_index,
        tangents=tangents,
    )
    return out, vmap


def _unit_tangent(t: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Where MikkTSpace gave no direction (a zero-angle sliver), any unit t _|_ n; else t."""
    bad = np.einsum("...i,...i->...", t, t) < 1e-24  # the rest is unit already (float64)
    if bad.any():
        nb = n[bad]
        axis = np.eye(3)[np.argmin(np.abs(nb), axis=-1)]  # the axis least parallel to n
        fill = axis - np.einsum("...i,...i->...", axis, nb)[..., None] * nb
        t = t.copy()
        t[bad] = fill / np.maximum(np.linalg.norm(fill, axis=-1, keepdims=True), 1e-300)
    return t


def _split(indices: np.ndarray, tan: np.ndarray, src: np.ndarray, n_v: int):
    """New corner indices and vmapping: one vertex per distinct (tangent, w) at each old vertex."""
    v = indices.ravel()
    t = tan.reshape(-1, 4)
    key = src.ravel() * 2 + (t[:, 3] > 0)  # corners from one group and sign share a tangent
    first = np.full(n_v, -3, np.int64)
    first[v] = key
    odd = np.flatnonzero(key != first[v])
    rank = np.zeros(len(v), np.int64)
    count = np.ones(n_v, np.int64)
    if len(odd):
        _rank_candidates(v, t, key, np.unique(v[odd]), rank, count)
    offset = np.cumsum(count) - count
    return (offset[v] + rank).reshape(indices.shape), np.repeat(np.arange(n_v), count)


def _rank_candidates(v, t, key, verts, rank, count) -> None:
    """At vertices with differing corners, number the tangents that differ beyond the tolerance."""
    cos_tol = np.cos(np.radians(SPLIT_ANGLE_DEG))
    at = np.flatnonzero(np.isin(v, verts))
    at = at[np.lexsort((key[at], v[at]))]
    bounds = np.flatnonzero(np.r_[True, v[at][1:] != v[at][:-1], True])
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        reps: list[int] = []  # one corner per distinct tangent at this vertex
        for c in at[lo:hi].tolist():
            for r, rc in enumerate(reps):
                if key[rc] == key[c] or (t[rc, 3] == t[c, 3] and t[rc, :3] @ t[c, :3] >= cos_tol):
                    rank[c] = r
                    break
            else:
                rank[c] = len(reps)
                reps.append(c)
        count[v[at[lo]]] = len(reps)
