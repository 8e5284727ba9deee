"""Per-vertex MikkTSpace tangents in glTF's convention (vectorised port; see docs/tangents.md).

``corner_tangents`` returns exactly what the reference (mikktspace.c, as the npm package
``mikktspace`` runs it) returns per corner. ``compute_tangents`` turns that into glTF TANGENTs:
w = -w_mikk because glTF's v axis points down, and a vertex is split where its corners disagree.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from texprep.errors import InputError
from texprep.geometry import _mikk_core
from texprep.geometry._mikk_core import mikk_corners, mikk_stages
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
    src, g_orient, make_table, mixed = mikk_stages(mesh.positions, mesh.normals, uv_gltf, mesh.indices)
    corners = _CornerTangents(src.ravel(), g_orient, mesh.indices.ravel(), mesh.normals)
    if mixed is not None:  # the groups tell which vertices may split: no pass over every key
        table = make_table()
        cand, some = mixed
        pending = mesh.n_vertices, cand if len(cand) else None, some
    elif src.size >= 3 * _mikk_core.THREAD_MIN_FACES:  # the group sums on a second thread
        with ThreadPoolExecutor(1) as pool:
            table = pool.submit(make_table)
            pending = _split_candidates(mesh.indices, corners.keys(), mesh.n_vertices)
            table = table.result()
    else:
        table = make_table()
        pending = _split_candidates(mesh.indices, corners.keys(), mesh.n_vertices)
    # glTF's v points down, so its bitangent sign is MikkTSpace's flipped; the default tangent of
    # corners no group reached (the last row) keeps w = -1, as MikkTSpace on bottom-left uvs
    # (Blender) writes it
    table[:-1, 3] *= -1
    corners.set_table(table)
    new_index, vmap, rep = _split(mesh.indices, corners, *pending)
    used = rep >= 0
    if used.all():
        tangents = corners.at(rep)
    else:
        tangents = np.empty((len(vmap), 4))
        tangents[used] = corners.at(rep[used])
        unused = ~used  # vertices no face uses get a placeholder
        n_unused = mesh.normals[vmap[unused]]
        tangents[unused, :3] = _unit_tangent(np.zeros((len(n_unused), 3)), n_unused)
        tangents[unused, 3] = 1.0
    if len(vmap) == mesh.n_vertices:  # nothing split: vmap is the identity
        out = mesh.replace(tangents=_frozen(tangents))
    else:  # every per-vertex field follows the split (a second UV set, the seam map)
        def take(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else _frozen(np.take(a, vmap, axis=0))

        out = mesh.replace(
            positions=take(mesh.positions), normals=take(mesh.normals), uvs=take(mesh.uvs),
            uvs1=take(mesh.uvs1), source_vertex=take(mesh.source_vertex),
            indices=_frozen(new_index), tangents=_frozen(tangents),
        )
    return out, vmap


def _frozen(a: np.ndarray) -> np.ndarray:
    """a (new, owned by nobody else) made read-only, so Mesh takes it without a copy."""
    if a.base is not None:
        a.base.setflags(write=False)
    a.setflags(write=False)
    return a


class _CornerTangents:
    """glTF tangent per corner, from the group table; rows are made only for the corners asked."""

    def __init__(self, src: np.ndarray, g_orient: np.ndarray, v: np.ndarray, normals: np.ndarray):
        self.src, self.v, self.normals = src, v, normals
        # glTF's w is +1 where the group does not preserve orientation (and -1 for the default)
        self.w_pos = np.r_[~g_orient, False].astype(np.int64)

    def keys(self, corners: np.ndarray | None = None) -> np.ndarray:
        """Key per corner (all, or those asked): corners from one group and sign share a tangent."""
        s = self.src if corners is None else self.src[corners]
        return s * 2 + self.w_pos[s]

    def set_table(self, table: np.ndarray) -> None:
        """The group table (with glTF's w); needed before ``at``."""
        t = table[:, :3]
        self.table = table
        self.bad = np.einsum("ij,ij->i", t, t) < 1e-24  # groups of zero-angle slivers

    def at(self, corners: np.ndarray) -> np.ndarray:
        g = self.src[corners]
        t = np.take(self.table, g, axis=0, mode="wrap")  # -1: the last row, the default
        fix = np.flatnonzero(self.bad[g])
        if len(fix):  # filled per corner, from its own normal
            n = self.normals[self.v[corners[fix]]]
            t[fix, :3] = _unit_tangent(t[fix, :3], n)
        return t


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


def _split_candidates(indices: np.ndarray, key: np.ndarray, n_v: int):
    """(n_v, the corners at vertices whose corners have different keys (None: there are none),
    some corner of each vertex (-1: unused))."""
    v = indices.ravel()
    some = np.full(n_v, -1, np.int64)
    some[v] = np.arange(len(v))  # whichever corner lands last: any one of the vertex's will do
    odd = np.flatnonzero(key != key[some][v])
    if not len(odd):
        return n_v, None, some
    mark = np.zeros(n_v, bool)
    mark[v[odd]] = True
    return n_v, np.flatnonzero(mark[v]), some


def _split(indices: np.ndarray, corners: _CornerTangents, n_v: int, candidates, some):
    """New corner indices, vmapping (one vertex per distinct (tangent, w) at each old vertex) and
    the corner whose tangent each new vertex takes (-1: unused).

    That corner is the last one of the new vertex; where a vertex has one key (all but the
    candidates) all its corners have one row, so ``some`` corner of it gives the same tangent.
    """
    v = indices.ravel()
    count = np.ones(n_v, np.int64)
    if candidates is None:
        new_index = v.astype(np.int64)  # nothing split: offset is the identity
    else:
        rank = _rank_candidates(v, corners, candidates, count)
        offset = np.cumsum(count) - count
        new_index = offset[v]
        new_index[candidates] += rank
    vmap = np.repeat(np.arange(n_v), count)
    rep = some[vmap]
    if candidates is not None:
        at = new_index[candidates]
        rep[at] = -1
        np.maximum.at(rep, at, candidates)
    return new_index.reshape(indices.shape), vmap, rep


def _rank_candidates(v, corners: _CornerTangents, cand, count) -> np.ndarray:
    """At vertices with differing corners, number the tangents that differ beyond the tolerance;
    returns the number of each corner of cand (in cand's order) and sets count per vertex."""
    cos_tol = np.cos(np.radians(SPLIT_ANGLE_DEG))
    kc = corners.keys(cand)
    order = np.lexsort((kc, v[cand]))
    at = cand[order]
    va, ka = v[at], kc[order]
    # corners of one vertex with one key have the same row (the same group, and the same normal
    # where a row is filled per corner): the first of each such run decides for all of it
    runs = np.flatnonzero(np.r_[True, (va[1:] != va[:-1]) | (ka[1:] != ka[:-1])])
    t = corners.at(at)[runs]  # row i belongs to run i
    w, xyz = t[:, 3].tolist(), t[:, :3]
    keys = ka[runs].tolist()
    vr = va[runs]
    bounds = np.flatnonzero(np.r_[True, vr[1:] != vr[:-1], True])
    local = np.zeros(len(runs), np.int64)
    for lo, hi in zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True):
        reps: list[int] = []  # one run (row) per distinct tangent at this vertex
        for c in range(lo, hi):
            for r, rc in enumerate(reps):
                if keys[rc] == keys[c] or (w[rc] == w[c] and xyz[rc] @ xyz[c] >= cos_tol):
                    local[c] = r
                    break
            else:
                local[c] = len(reps)
                reps.append(c)
        count[vr[lo]] = len(reps)
    rank = np.empty(len(cand), np.int64)
    rank[order] = np.repeat(local, np.diff(np.r_[runs, len(at)]))
    return rank
