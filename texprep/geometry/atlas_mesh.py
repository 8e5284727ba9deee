"""The welded mesh the atlas method works on: face frames, gradients and the dual graph.

Everything is per face or per dual edge (a pair of faces sharing a manifold, consistently
oriented edge), computed once with numpy; the chart stages only index into it.
"""

from __future__ import annotations

import numpy as np

from texprep.metrics.charts import weld_positions


class ChartMesh:
    """Welded positions ``P`` (V, 3), faces ``tri`` (F, 3) and what charting needs of them.

    - ``area``, ``normal``, ``centroid`` per face; ``good`` marks faces with a usable area.
    - ``gx``, ``gy`` (F, 3): d/dx and d/dy of a linear function from its corner values, in the
      face's own orthonormal frame (x along corner 0 -> 1), so J = [gx.u, gy.u; gx.v, gy.v].
    - dual edges ``f1``, ``f2`` (faces), ``elen`` (edge length) and the four corners
      ``c1a, c1b`` (in f1) and ``c2a, c2b`` (in f2) holding the edge's two end vertices (also
      as pairs ``c1``, ``c2`` (E, 2)).
    - ``half_edge_len`` and ``twin`` per half-edge 3 f + e (corner e -> e + 1): the opposite half-edge, or -1;
      ``twin_face`` its face (-1), ``next_half_edge`` the half-edge after it in its face.
    - ``boundary_len`` per face: length of its edges that join no other face (cuts included).
    """

    def __init__(self, positions: np.ndarray, indices: np.ndarray):
        weld = weld_positions(positions)
        n = int(weld.max()) + 1
        P = np.empty((n, 3))
        P[weld] = positions
        self.weld = weld  # source vertex -> welded vertex
        self.P = P
        self.tri = tri = weld[indices]
        nf = len(tri)
        self.nf = nf
        p0, p1, p2 = P[tri[:, 0]], P[tri[:, 1]], P[tri[:, 2]]
        e1, e2 = p1 - p0, p2 - p0
        cross = np.cross(e1, e2)
        a2 = np.linalg.norm(cross, axis=1)
        self.area = 0.5 * a2
        tiny = 1e-12 * float(a2.max()) if nf else 0.0
        l1 = np.linalg.norm(e1, axis=1)
        self.good = (a2 > tiny) & (l1 > 0)
        safe = np.where(self.good, a2, 1.0)
        self.normal = cross / safe[:, None]
        self.centroid = (p0 + p1 + p2) / 3.0
        x = e1 / np.where(l1 > 0, l1, 1.0)[:, None]
        y = np.cross(self.normal, x)
        zero = np.zeros(nf)
        X = np.stack([zero, l1, np.einsum("ij,ij->i", e2, x)], 1)
        Y = np.stack([zero, zero, np.einsum("ij,ij->i", e2, y)], 1)
        inv = (1.0 / safe)[:, None]
        self.gx = (Y[:, [1, 2, 0]] - Y[:, [2, 0, 1]]) * inv
        self.gy = (X[:, [2, 0, 1]] - X[:, [1, 2, 0]]) * inv
        self.gx[~self.good] = 0.0
        self.gy[~self.good] = 0.0
        # half-edge 3 f + e runs corner e -> e + 1: its length from the edge vectors at hand
        # (a vector and its negative have the same norm, bit for bit)
        self._dual_edges(np.linalg.norm(np.stack([e1, p2 - p1, e2], 1), axis=2).reshape(-1))
        self._corners: VertexCorners | None = None

    @property
    def corners(self) -> VertexCorners:
        """The corners of each welded vertex (built once: the merge and the border pass share it)."""
        if self._corners is None:
            self._corners = VertexCorners(self)
        return self._corners

    def _dual_edges(self, hl: np.ndarray) -> None:
        tri, nf = self.tri, self.nf
        a = tri.reshape(-1)
        b = tri[:, [1, 2, 0]].reshape(-1)  # half-edge h = 3 f + e runs corner e -> e + 1
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo.astype(np.int64) * len(self.P) + hi
        order = stable_argsort(key)
        k = key[order]
        start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
        count = np.diff(np.r_[start, len(k)])
        two = start[count == 2]  # an edge of 3+ faces is non-manifold: charts are cut there
        h1, h2 = order[two], order[two + 1]
        keep = (a[h1] == b[h2]) & self.good[h1 // 3] & self.good[h2 // 3]  # opposite directions
        h1, h2 = h1[keep], h2[keep]
        self.f1, self.f2 = h1 // 3, h2 // 3
        self.c1a = h1
        self.c1b = 3 * self.f1 + (h1 % 3 + 1) % 3
        self.c2a = 3 * self.f2 + (h2 % 3 + 1) % 3  # h2 runs b -> a, so a is its next corner
        self.c2b = h2
        self.c1 = np.stack([self.c1a, self.c1b], 1)  # the edge's corners (a, b) in f1, and in f2
        self.c2 = np.stack([self.c2a, self.c2b], 1)
        self.half_edge_len = hl  # length of half-edge 3 f + e
        self.elen = hl[h1]
        self.twin = np.full(3 * nf, -1, dtype=np.int64)  # the other half of a chartable edge
        self.twin[h1], self.twin[h2] = h2, h1
        self.twin_face = np.where(self.twin >= 0, self.twin // 3, -1)  # the face across, -1 none
        self.next_half_edge = (3 * np.arange(nf)[:, None] + np.array([1, 2, 0])).reshape(-1)
        paired = np.zeros(3 * nf, dtype=bool)
        paired[h1] = paired[h2] = True
        self.boundary_len = np.bincount(np.flatnonzero(~paired) // 3, hl[~paired], nf)


def stable_argsort(key: np.ndarray) -> np.ndarray:
    """``np.argsort(key, kind="stable")`` of integer keys >= 0, faster: each key made
    unique by its index (key * n + i), so numpy's quicksort (SIMD sorting where the CPU has it)
    gives the same order. Keys too large for that fall back to the stable sort."""
    n = len(key)
    if n == 0 or key.min() < 0 or (int(key.max()) + 1) * n >= 2**63:
        return np.argsort(key, kind="stable")
    return np.argsort(key.astype(np.int64) * n + np.arange(n))


def sorted_unique(x: np.ndarray) -> np.ndarray:
    """``np.unique(x)`` of integers by a sort: numpy 2's hashing unique is slower here (docs/performance.md)."""
    s = np.sort(x)
    return s[np.r_[True, s[1:] != s[:-1]]] if len(s) else s


def group_extreme(values: np.ndarray, group: np.ndarray, k: int, largest: bool = False) -> np.ndarray:
    """Per group 0..k-1 (each non-empty), the index of its smallest value, the lowest index on a
    tie (``largest``: its largest value, the highest index on a tie): the first (last) entry of
    each group in ``np.lexsort((values, group))`` order, without the sort."""
    if np.isnan(values).any():  # NaN sorts last, which the reductions below do not know
        order = np.lexsort((values, group))
        edge = np.flatnonzero(np.diff(group[order])) + 1
        return order[np.r_[edge - 1, len(order) - 1]] if largest else order[np.r_[0, edge]]
    best = np.full(k, -np.inf if largest else np.inf)
    (np.maximum if largest else np.minimum).at(best, group, values)
    at = np.flatnonzero(values == best[group])
    out = np.full(k, -1 if largest else len(values), dtype=np.int64)
    (np.maximum if largest else np.minimum).at(out, group[at], at)
    return out


class VertexCorners:
    """Corners (3 f + j) of each welded vertex, as CSR."""

    def __init__(self, cm: ChartMesh):
        flat = cm.tri.reshape(-1)
        self.order = stable_argsort(flat)
        self.start = np.searchsorted(flat[self.order], np.arange(len(cm.P) + 1))

    def expand(self, verts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row, corner) for every corner of every entry of ``verts``."""
        lo, hi = self.start[verts], self.start[verts + 1]
        count = hi - lo
        row = np.repeat(np.arange(len(verts)), count)
        offset = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        return row, self.order[lo[row] + offset]


def boundary_segments(cm: ChartMesh, chart: np.ndarray, faces: np.ndarray, cuv: np.ndarray):
    """Half-edges of ``faces`` whose other side is not in the same ``chart`` (or is none).

    Returns (half-edge ids, UV start (S, 2), UV end, start vertex, end vertex).
    """
    across = np.append(chart, -2)[cm.twin_face.reshape(-1, 3)[faces]]  # no face across: -2
    h = (3 * faces[:, None] + np.arange(3))[across != chart[faces][:, None]]
    nxt = cm.next_half_edge[h]
    flat = cuv.reshape(-1, 2)
    tri = cm.tri.reshape(-1)
    return h, flat[h], flat[nxt], tri[h], tri[nxt]


def uv_corner_angles(cuv_faces: np.ndarray) -> np.ndarray:
    """(n, 3) UV angle at each corner of the given faces' corner UVs (n, 3, 2)."""
    nxt = cuv_faces[:, [1, 2, 0]] - cuv_faces
    prv = cuv_faces[:, [2, 0, 1]] - cuv_faces
    cross = nxt[..., 0] * prv[..., 1] - nxt[..., 1] * prv[..., 0]
    dot = nxt[..., 0] * prv[..., 0] + nxt[..., 1] * prv[..., 1] + 0.0  # + 0.0: -0 + -0 is +0
    return np.arctan2(np.abs(cross), dot)


def corner_angle(cuv: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """UV angle at the given corners (3 f + j) of the corner UVs ``cuv`` (F, 3, 2): the numbers
    uv_corner_angles gives for those corners, without the work on the faces' other corners."""
    flat = cuv.reshape(-1, 2)
    base = corner - corner % 3
    here = flat[corner]
    nxt = flat[base + (corner % 3 + 1) % 3] - here
    prv = flat[base + (corner % 3 + 2) % 3] - here
    cross = nxt[:, 0] * prv[:, 1] - nxt[:, 1] * prv[:, 0]
    dot = nxt[:, 0] * prv[:, 0] + nxt[:, 1] * prv[:, 1] + 0.0
    return np.arctan2(np.abs(cross), dot)


FULL_TURN = 2 * np.pi * (1 + 1e-7)  # corner angles around a vertex past this overlap in UV
