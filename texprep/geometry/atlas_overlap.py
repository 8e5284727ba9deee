"""Do chart boundaries cross in UV? Segment intersection over a hashed grid, vectorised.

Two flattened pieces overlap exactly when their boundaries cross (or one holds the other, which
a merge of neighbours that share an edge cannot produce), so a merge or a new chart is checked
on its boundary segments only. Segments that share a mesh vertex at the same UV never count: they meet there (the same vertex
at two UVs is a slit, and its two sides are tested).
"""

from __future__ import annotations

import numpy as np

from texprep.geometry.atlas_mesh import sorted_unique


def crossings(group: np.ndarray, side: np.ndarray, a: np.ndarray, b: np.ndarray,
              va: np.ndarray, vb: np.ndarray, n_groups: int) -> np.ndarray:
    """Per group, the number of crossing segment pairs taken from different ``side`` values.

    ``a``, ``b`` (S, 2) are the segments' UV ends and ``va``, ``vb`` their mesh vertices. Give
    every segment its own side to find self-crossings of one boundary.
    """
    out = np.zeros(n_groups, dtype=np.int64)
    if len(group) < 2:
        return out
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    length = np.linalg.norm(b - a, axis=1)
    # one cell size per group: its mean segment length (a segment spans few cells)
    cell = np.bincount(group, length, n_groups) / np.maximum(np.bincount(group, minlength=n_groups), 1)
    cell = np.maximum(cell, 1e-300)[group]
    c0 = np.floor(lo / cell[:, None]).astype(np.int64)
    c1 = np.floor(hi / cell[:, None]).astype(np.int64)
    span = np.minimum(c1 - c0 + 1, 64)  # a rare long segment is cut off at 64 cells a side
    count = span[:, 0] * span[:, 1]
    seg = np.repeat(np.arange(len(group)), count)
    k = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    cx = c0[seg, 0] + k % span[seg, 0]
    cy = c0[seg, 1] + k // span[seg, 0]
    key = _cell_key(group[seg], cx, cy)
    order = np.argsort(key)  # any order within a cell: its pairs are deduplicated and counted
    key, seg = key[order], seg[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    size = np.diff(np.r_[start, len(key)])
    multi = size > 1
    if not multi.any():
        return out
    # all pairs within each cell (cells hold few segments)
    s, n = start[multi], size[multi]
    pairs_per = n * (n - 1) // 2
    cell_of = np.repeat(np.arange(len(s)), pairs_per)
    r = np.arange(int(pairs_per.sum())) - np.repeat(np.cumsum(pairs_per) - pairs_per, pairs_per)
    i, j = _pair_index(r, n[cell_of])
    p, q = seg[s[cell_of] + i], seg[s[cell_of] + j]
    mixed = side[p] != side[q]
    p, q = p[mixed], q[mixed]
    pair = sorted_unique(np.minimum(p, q) * len(group) + np.maximum(p, q))  # a pair in two cells once
    p, q = pair // len(group), pair % len(group)
    pa, pb, qa, qb = va[p], vb[p], va[q], vb[q]
    keep = ~(_joined(pa, qa, a, a, p, q) | _joined(pa, qb, a, b, p, q)
             | _joined(pb, qa, b, a, p, q) | _joined(pb, qb, b, b, p, q))
    p, q = p[keep], q[keep]
    hit = _cross(a[p], b[p], a[q], b[q])
    np.add.at(out, group[p[hit]], 1)
    return out


def _joined(vx: np.ndarray, vy: np.ndarray, ux: np.ndarray, uy: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Pairs (i, j) whose ends (mesh vertices vx, vy; UVs ux[i], uy[j]) are the same vertex at the
    same UV: the segments are joined there. UVs are compared only where the vertices match."""
    out = vx == vy
    same = np.flatnonzero(out)
    out[same] = np.all(ux[i[same]] == uy[j[same]], axis=1)
    return out


def _cell_key(g: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """A 64-bit key per (group, cell) (a hash: a collision only adds pairs to test)."""
    with np.errstate(over="ignore"):
        h = g.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
        h ^= cx.astype(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
        h ^= cy.astype(np.uint64) * np.uint64(0x165667B19E3779F9)
    return h.view(np.int64)


def _pair_index(r: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The r-th pair (i < j) of n items, in the order (0,1), (0,2), ..., (1,2), ..."""
    # row i starts at i * n - i * (i + 1) / 2; solve for i, then fix rounding
    nf = n.astype(np.float64)
    i = np.floor((2 * nf - 1 - np.sqrt((2 * nf - 1) ** 2 - 8 * r)) / 2).astype(np.int64)
    i = np.clip(i, 0, n - 2)
    row = i * n - i * (i + 1) // 2
    over = r < row
    i[over] -= 1
    row = i * n - i * (i + 1) // 2
    under = r >= row + (n - 1 - i)
    i[under] += 1
    row = i * n - i * (i + 1) // 2
    return i, r - row + i + 1


def _cross(p1, p2, q1, q2) -> np.ndarray:
    """Segments p1p2 and q1q2 properly cross (touching within a relative 1e-9 does not count)."""
    def orient(a, b, c):
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

    scale = np.maximum(np.linalg.norm(p2 - p1, axis=1), np.linalg.norm(q2 - q1, axis=1)) ** 2
    eps = 1e-9 * scale
    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return (((d1 > eps) & (d2 < -eps)) | ((d1 < -eps) & (d2 > eps))) & (
        ((d3 > eps) & (d4 < -eps)) | ((d3 < -eps) & (d4 > eps))
    )
