"""Loop (smooth) and midpoint (flat) subdivision on welded positions, UVs carried per corner.

Two index buffers travel together: ``faces`` index the welded positions (one vertex per point
of the surface, so seams cannot crack) and ``uv_faces`` index the UV vertices (split at seams,
as the input mesh was). ``uv_to_pos[a]`` is the welded vertex UV vertex ``a`` belongs to. Each
level splits every triangle into four; positions follow the scheme, UVs are always linear
(face-varying, as OpenSubdiv's linear boundary interpolation). All steps are numpy
array operations (docs/bake.md has the masks and the measurement that chose this over pymeshlab).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from texprep.errors import InputError
from texprep.geometry.rows import group_rows, unique
from texprep.types import Mesh

SCHEMES = ("midpoint", "loop")
MAX_FACES = 50_000_000  # beyond this the bake needs more than ~16 GB: refuse rather than swap


@dataclass(frozen=True)
class Subdivided:
    """Welded positions + faces, and UV vertices + faces with their welded vertex."""

    positions: np.ndarray  # (P, 3) welded
    faces: np.ndarray  # (F, 3) into positions
    uvs: np.ndarray  # (A, 2) UV vertices
    uv_faces: np.ndarray  # (F, 3) into uvs, same face order
    uv_to_pos: np.ndarray  # (A,) welded vertex of each UV vertex

    def mesh(self, name: str = "mesh", normals: np.ndarray | None = None) -> Mesh:
        """One vertex per UV vertex (glTF's single index buffer); source_vertex = welded vertex."""
        return Mesh(self.positions[self.uv_to_pos], self.uv_faces,
                    normals=None if normals is None else normals[self.uv_to_pos],
                    uvs=self.uvs, name=name, source_vertex=self.uv_to_pos)


def weld(mesh: Mesh, by: str = "position") -> Subdivided:
    """Split ``mesh`` into welded topology + UV topology; by bit-equal position or source_vertex."""
    if mesh.uvs is None:
        raise InputError("subdivide needs UVs: put a uv stage before it", mesh.name)
    if by == "source" and mesh.source_vertex is not None:
        key = mesh.source_vertex
        dense = dense_groups(key)
        _, first, inverse = dense if dense is not None else np.unique(key, return_index=True, return_inverse=True)
    else:
        view = np.ascontiguousarray(mesh.positions).view(np.dtype((np.void, 24))).ravel()
        _, first, inverse = np.unique(view, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    return Subdivided(mesh.positions[first], inverse[mesh.indices], mesh.uvs, mesh.indices, inverse)


def dense_groups(key: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """np.unique(key, return_index=True, return_inverse=True) when ``key`` holds every id
    0..m-1 (a subdivided mesh's source_vertex: its welded vertex); None otherwise. O(n), no sort."""
    if not len(key) or key.min() < 0:
        return None
    m = int(key.max()) + 1
    if m > len(key) or not np.bincount(key, minlength=m).all():
        return None
    first = np.full(m, len(key), np.intp)
    np.minimum.at(first, key, np.arange(len(key)))  # the first index of each id (numpy orders no repeated assignment)
    return np.arange(m, dtype=key.dtype), first, np.asarray(key, np.intp)


def _edges(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Unique undirected edges (E, 2) and, per face slot (F, 3), its edge id; slot k = (k, k+1)."""
    a, b = faces, faces[:, [1, 2, 0]]
    key = (np.minimum(a, b).astype(np.int64) * n + np.maximum(a, b)).ravel()
    uniq, _, inv = unique(key, max(n * n - 1, 1).bit_length(), consume=True)
    return np.column_stack([uniq // n, uniq % n]), inv.reshape(-1, 3)


def _sum_at(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Row sums of ``values`` grouped by ``index`` (bincount per column: faster than add.at)."""
    return np.column_stack([np.bincount(index, values[:, k], minlength=n) for k in range(values.shape[1])])


def _loop_positions(pos: np.ndarray, faces: np.ndarray, edges: np.ndarray, slot_edge: np.ndarray) -> np.ndarray:
    """Loop's even (moved old) and odd (edge) vertices; boundary and non-manifold edges stay midpoints."""
    n, ne = len(pos), len(edges)
    count = np.bincount(slot_edge.ravel(), minlength=ne)
    opposite = pos[faces[:, [2, 0, 1]]].reshape(-1, 3)  # slot k's opposite corner
    opp_sum = _sum_at(slot_edge.ravel(), opposite, ne)
    ea, eb = pos[edges[:, 0]], pos[edges[:, 1]]
    interior = count == 2
    odd = 0.5 * (ea + eb)
    odd[interior] = 0.375 * (ea[interior] + eb[interior]) + 0.125 * opp_sum[interior]
    # even: (1 - k beta) v + beta * sum of neighbours (Loop 1987); boundary: 3/4 v + 1/8 (b1 + b2)
    both = np.concatenate([edges[:, 0], edges[:, 1]])
    other = pos[np.concatenate([edges[:, 1], edges[:, 0]])]
    valence = np.bincount(both, minlength=n).astype(np.float64)
    nsum = _sum_at(both, other, n)
    k = np.maximum(valence, 1.0)
    beta = (0.625 - (0.375 + 0.25 * np.cos(2 * np.pi / k)) ** 2) / k
    even = (1.0 - k * beta)[:, None] * pos + beta[:, None] * nsum
    bnd = ~interior
    if bnd.any():
        bboth = np.concatenate([edges[bnd, 0], edges[bnd, 1]])
        bother = pos[np.concatenate([edges[bnd, 1], edges[bnd, 0]])]
        bcount = np.bincount(bboth, minlength=n)
        bsum = _sum_at(bboth, bother, n)
        on = bcount > 0
        even[on] = pos[on]  # corners of non-manifold fans stay put
        two = bcount == 2
        even[two] = 0.75 * pos[two] + 0.125 * bsum[two]
    return np.concatenate([even, odd])


def _split_faces(faces: np.ndarray, slot_edge: np.ndarray, n: int) -> np.ndarray:
    """Each face (v0 v1 v2) -> four, children of face i at rows 4i..4i+3, winding kept."""
    e = slot_edge + n  # edge vertex ids follow the old vertices
    v0, v1, v2 = faces[:, 0], faces[:, 1], faces[:, 2]
    e0, e1, e2 = e[:, 0], e[:, 1], e[:, 2]
    return np.stack([np.column_stack([v0, e0, e2]), np.column_stack([v1, e1, e0]),
                     np.column_stack([v2, e2, e1]), np.column_stack([e0, e1, e2])], axis=1).reshape(-1, 3)


def subdivide_once(s: Subdivided, scheme: str = "midpoint") -> Subdivided:
    """One level: 4x faces. Positions by ``scheme``; UVs linear on the UV topology."""
    n, na = len(s.positions), len(s.uvs)
    edges, slot_edge = _edges(s.faces, n)
    if scheme == "loop":
        pos = _loop_positions(s.positions, s.faces, edges, slot_edge)
    else:
        pos = np.concatenate([s.positions, 0.5 * (s.positions[edges[:, 0]] + s.positions[edges[:, 1]])])
    uv_edges, uv_slot = _edges(s.uv_faces, na)
    uvs = np.concatenate([s.uvs, 0.5 * (s.uvs[uv_edges[:, 0]] + s.uvs[uv_edges[:, 1]])])
    # a UV edge vertex lies on the welded edge of the same face slot
    edge_of_uv_edge = np.empty(len(uv_edges), np.int64)
    edge_of_uv_edge[uv_slot.ravel()] = slot_edge.ravel()
    uv_to_pos = np.concatenate([s.uv_to_pos, n + edge_of_uv_edge])
    return Subdivided(pos, _split_faces(s.faces, slot_edge, n), uvs, _split_faces(s.uv_faces, uv_slot, na), uv_to_pos)


BAKE_BYTES_PER_FACE = 600  # peak bytes of a bake (subdivide, displace, tangents, weld, glb) per final face
BAKE_BASE_BYTES = 200 << 20  # the interpreter, numpy, the model and its maps (measured ~150 MiB)


def check_memory(faces: int, levels: int) -> None:
    """Refuse ``faces`` (after ``levels`` splits) when a bake's estimated peak does not fit in what
    this process may still take (texprep.memory): it died as ``internal: MemoryError`` after a
    minute at 7.45 GB instead (issue 22, B13). Figures: docs/bake.md, "Memory bound"."""
    from texprep import memory

    need = BAKE_BASE_BYTES + BAKE_BYTES_PER_FACE * faces
    room = memory.available()
    if room is not None and need > room[0]:
        raise InputError(f"level {levels} makes {faces:,} faces, which needs about {memory.gib(need)} of memory; "
                         f"this machine has {memory.gib(room[0])} {room[1]}: ask a lower level or fewer max_faces")


def subdivide(s: Subdivided, levels: int, scheme: str = "midpoint") -> Subdivided:
    """``levels`` times ``subdivide_once`` (faces x 4**levels); InputError past MAX_FACES."""
    if scheme not in SCHEMES:
        raise InputError(f"scheme must be one of {', '.join(map(repr, SCHEMES))}, got {scheme!r}")
    if len(s.faces) * 4**levels > MAX_FACES:
        raise InputError(f"level {levels} would make {len(s.faces) * 4**levels:,} faces from "
                         f"{len(s.faces):,}, over the limit of {MAX_FACES:,}: ask a lower level")
    check_memory(len(s.faces) * 4**levels, levels)
    for _ in range(levels):
        s = subdivide_once(s, scheme)
    return s


def boundary_edges(faces: np.ndarray, n: int) -> int:
    """Edges used by exactly one face (0 on a closed surface)."""
    _, slot_edge = _edges(faces, n)
    return int((np.bincount(slot_edge.ravel()) == 1).sum())


def weld_vertices(mesh: Mesh) -> Mesh:
    """Merge vertices whose written (float32) position, normal, UVs and tangent all agree."""
    cols = [mesh.positions, mesh.normals, mesh.uvs, mesh.uvs1, mesh.tangents]
    rows = np.ascontiguousarray(np.column_stack([c.astype(np.float32) for c in cols if c is not None]))
    words = rows.view(np.uint32)  # bit-identical rows: -0.0 and NaNs as written
    inverse, _, first = group_rows(*(words[:, j] for j in range(words.shape[1])), first=True)
    if len(first) == mesh.n_vertices:
        return mesh
    kept = np.sort(first)  # first copies in their original order: deterministic output
    remap = np.empty(mesh.n_vertices, np.int64)
    remap[kept] = np.arange(len(kept))
    canon = remap[first[inverse]]  # each vertex -> its group's first copy, renumbered
    first = kept

    def pick(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a[first]

    return Mesh(mesh.positions[first], canon[mesh.indices], normals=pick(mesh.normals), uvs=pick(mesh.uvs),
                tangents=pick(mesh.tangents), name=mesh.name, uvs1=pick(mesh.uvs1),
                source_vertex=pick(mesh.source_vertex))
