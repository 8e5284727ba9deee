"""UV charts, seams and flipped faces from one index buffer (definitions in docs/metrics.md).

Vertices are identified by value: a *position id* welds equal positions (or comes from a
layout's vmapping) and a *UV vertex* is a (position id, u, v) triple. Two faces are in the same
chart when they share an edge with the same UV vertices at both ends; a seam is an edge shared
by two or more faces in 3D whose sides do not all carry the same UV vertices.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

_MIX = np.uint64(0x9E3779B97F4A7C15)  # golden-ratio odd constant for a cheap multiplicative hash


class UVTopology(NamedTuple):
    """Per-face chart ids and the seam edges (as corner vertex pairs, each edge once)."""

    chart_id: np.ndarray
    n_charts: int
    seam_a: np.ndarray  # vertex index of one end of each seam edge
    seam_b: np.ndarray


def _bits(x: np.ndarray) -> np.ndarray:
    """Float64 bit patterns as int64, with -0.0 folded onto +0.0 so equal values match."""
    return np.ascontiguousarray(x + 0.0, dtype=np.float64).view(np.int64)


def group_ids(*cols: np.ndarray) -> tuple[np.ndarray, int]:
    """Dense ids of equal rows over int64 columns: sort a hash, verify only the duplicates."""
    h = np.zeros(len(cols[0]), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for c in cols:
            h = (h ^ c.view(np.uint64)) * _MIX
            h ^= h >> np.uint64(31)
    order = np.argsort(h)
    hs = h[order]
    dup = np.nonzero(hs[1:] == hs[:-1])[0]
    a, b = order[dup], order[dup + 1]
    if all(np.array_equal(c[a], c[b]) for c in cols):
        new = np.ones(len(order), dtype=np.int64)
        new[0] = 0
        new[dup + 1] = 0
        ids = np.empty(len(order), dtype=np.int64)
        ids[order] = np.cumsum(new)
        return ids, int(ids.max()) + 1 if len(ids) else 0
    order = np.lexsort(cols[::-1])  # hash collision: exact (slower) grouping
    stacked = np.stack([c[order] for c in cols], axis=1)
    new = np.r_[True, np.any(stacked[1:] != stacked[:-1], axis=1)]
    ids = np.empty(len(order), dtype=np.int64)
    ids[order] = np.cumsum(new) - 1
    return ids, int(new.sum())


def weld_positions(positions: np.ndarray) -> np.ndarray:
    """Position id per vertex: vertices with bit-equal coordinates share an id."""
    b = _bits(positions)
    return group_ids(b[:, 0], b[:, 1], b[:, 2])[0]


def uv_topology(indices: np.ndarray, pos_id: np.ndarray, uv: np.ndarray) -> UVTopology:
    """Charts (UV-edge-connected faces) and seam edges for a triangle list."""
    n_faces = len(indices)
    ub = _bits(uv)
    uv_id, n_uv = group_ids(pos_id, ub[:, 0], ub[:, 1])
    small = np.int32 if max(len(pos_id), n_uv) < 2**31 else np.int64  # halves the traffic
    pos_id = pos_id.astype(small, copy=False)
    uv_id = uv_id.astype(small, copy=False)
    pa = pos_id[indices]  # half-edge h = 3 f + e runs from corner e to corner e + 1
    pb = np.concatenate([pa[:, 1:], pa[:, :1]], axis=1).reshape(-1)
    pa = pa.reshape(-1)
    ua = uv_id[indices]
    ubb = np.concatenate([ua[:, 1:], ua[:, :1]], axis=1).reshape(-1)
    ua = ua.reshape(-1)
    n_pos = np.int64(pos_id.max()) + 1
    key = np.minimum(pa, pb).astype(np.int64) * n_pos + np.maximum(pa, pb)
    # a UV vertex implies its position, so the unordered UV pair names the side exactly
    key2 = np.minimum(ua, ubb).astype(np.int64) * np.int64(n_uv) + np.maximum(ua, ubb)
    collapsed = np.nonzero(pa == pb)[0]
    if len(collapsed):  # an edge collapsed in 3D joins nothing: give each a unique key
        key[collapsed] = -1 - np.arange(len(collapsed))
    order = np.argsort(key)
    ks = key[order]
    same_key = ks[1:] == ks[:-1]
    if (same_key[1:] & same_key[:-1]).any():  # non-manifold: sort those edges' sides by UV
        gid = np.cumsum(np.r_[True, ~same_key]) - 1
        big = np.nonzero(np.bincount(gid)[gid] > 2)[0]
        order[big] = order[big][np.lexsort((key2[order[big]], ks[big]))]
    k2s = key2[order]
    same_uv = same_key & (k2s[1:] == k2s[:-1])
    # CSR with three slots per face: the UV-continuous neighbour across each edge, else itself
    nbr = np.repeat(np.arange(n_faces, dtype=np.int64), 3)
    nbr[order[:-1][same_uv]] = order[1:][same_uv] // 3
    graph = csr_matrix(
        (np.ones(3 * n_faces), nbr, np.arange(0, 3 * n_faces + 1, 3)), shape=(n_faces, n_faces)
    )
    n_charts, chart_id = connected_components(graph, directed=True, connection="weak")
    cut = np.nonzero(same_key & ~same_uv)[0]
    _, first = np.unique(ks[cut], return_index=True)  # one entry per seam edge
    h = order[cut[first]]
    corners = indices.reshape(-1)
    nxt = h - h % 3 + (h % 3 + 1) % 3
    return UVTopology(chart_id.astype(np.int64), int(n_charts), corners[h], corners[nxt])


def flipped_faces(area_uv: np.ndarray, chart_id: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Valid faces whose UV orientation opposes their chart's majority (by signed UV area)."""
    signed = np.bincount(chart_id, weights=np.where(valid, area_uv, 0.0))
    positive = signed[chart_id] >= 0
    return valid & ((area_uv < 0) == positive)
