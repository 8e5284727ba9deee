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
      ``c1a, c1b`` (in f1) and ``c2a, c2b`` (in f2) holding the edge's two end vertices.
    - ``half_edge_len`` and ``twin`` per half-edge 3 f + e (corner e -> e + 1): the opposite half-edge, or -1.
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
        self._dual_edges()

    def _dual_edges(self) -> None:
        tri, nf = self.tri, self.nf
        a = tri.reshape(-1)
        b = tri[:, [1, 2, 0]].reshape(-1)  # half-edge h = 3 f + e runs corner e -> e + 1
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo.astype(np.int64) * len(self.P) + hi
        order = np.argsort(key, kind="stable")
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
        hl = np.linalg.norm(self.P[a] - self.P[b], axis=1)
        self.half_edge_len = hl  # length of half-edge 3 f + e
        self.elen = hl[h1]
        self.twin = np.full(3 * nf, -1, dtype=np.int64)  # the other half of a chartable edge
        self.twin[h1], self.twin[h2] = h2, h1
        paired = np.zeros(3 * nf, dtype=bool)
        paired[h1] = paired[h2] = True
        self.boundary_len = np.bincount(np.flatnonzero(~paired) // 3, hl[~paired], nf)


class VertexCorners:
    """Corners (3 f + j) of each welded vertex, as CSR."""

    def __init__(self, cm: ChartMesh):
        flat = cm.tri.reshape(-1)
        self.order = np.argsort(flat, kind="stable")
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
    h = (3 * faces[:, None] + np.arange(3)).ravel()
    tw = cm.twin[h]
    other = np.where(tw >= 0, chart[np.maximum(tw, 0) // 3], -2)
    h = h[other != chart[h // 3]]
    nxt = h - h % 3 + (h % 3 + 1) % 3
    flat = cuv.reshape(-1, 2)
    tri = cm.tri.reshape(-1)
    return h, flat[h], flat[nxt], tri[h], tri[nxt]


def uv_corner_angles(cuv_faces: np.ndarray) -> np.ndarray:
    """(n, 3) UV angle at each corner of the given faces' corner UVs (n, 3, 2)."""
    nxt = np.roll(cuv_faces, -1, axis=1) - cuv_faces
    prv = np.roll(cuv_faces, 1, axis=1) - cuv_faces
    cross = nxt[..., 0] * prv[..., 1] - nxt[..., 1] * prv[..., 0]
    dot = (nxt * prv).sum(-1)
    return np.arctan2(np.abs(cross), dot)


FULL_TURN = 2 * np.pi * (1 + 1e-7)  # corner angles around a vertex past this overlap in UV
