"""UV charts, seams and flipped faces from one index buffer (definitions in docs/metrics.md).

Vertices are identified by value: a *position id* welds equal positions (or comes from a
layout's vmapping) and a *UV vertex* is a (position id, u, v) triple. Two faces are in the same
chart when they share an edge with the same UV vertices at both ends; a seam is an edge shared
by two or more faces in 3D whose sides do not all carry the same UV vertices.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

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


def _sort_with_index(key: np.ndarray, bits: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Stable argsort of non-negative int64 ``key`` (< 2**bits) as (order, key[order]).

    Packs each key with its index into one int64 and sorts the values (SIMD np.sort is several
    times faster than argsort); None when the pair does not fit in 63 bits.
    """
    nb = max(1, (len(key) - 1).bit_length())
    if bits + nb > 63:
        return None
    packed = key << nb
    packed |= np.arange(len(key), dtype=np.int64)
    packed.sort()
    order = packed & ((1 << nb) - 1)
    packed >>= nb
    return order, packed


def group_ids(*cols: np.ndarray) -> tuple[np.ndarray, int]:
    """Dense ids of equal rows over int64 columns: sort a hash, verify only the duplicates.

    Ids are the rank of each row's hash among the distinct hashes (exact grouping on a
    collision).
    """
    n = len(cols[0])
    h = np.zeros(n, dtype=np.uint64)
    with np.errstate(over="ignore"):
        for c in cols:
            h ^= c.view(np.uint64)
            h *= _MIX
            h ^= h >> np.uint64(31)
    # sort (top hash bits, index) packed in one word, then restore full-hash order where
    # two rows share the top bits (rare: about n^2 / 2^(65 - log2 n) pairs)
    nb = max(1, (n - 1).bit_length())
    packed = (h >> np.uint64(nb)) << np.uint64(nb)
    packed |= np.arange(n, dtype=np.uint64)
    packed.sort()
    order = (packed & np.uint64((1 << nb) - 1)).astype(np.int64)
    hs = h[order]
    top = packed >> np.uint64(nb)
    tie = np.nonzero(top[1:] == top[:-1])[0]
    if len(tie) and (hs[tie + 1] < hs[tie]).any():
        m = np.unique(np.concatenate([tie, tie + 1]))  # whole runs of equal top bits
        order[m] = order[m][np.lexsort((hs[m], top[m]))]
        hs[m] = h[order[m]]
    del packed, top
    dup = np.nonzero(hs[1:] == hs[:-1])[0]
    a, b = order[dup], order[dup + 1]
    if all(np.array_equal(c[a], c[b]) for c in cols):
        new = np.ones(n, dtype=np.int64)
        new[0] = 0
        new[dup + 1] = 0
        ids = np.empty(n, dtype=np.int64)
        ids[order] = np.cumsum(new)
        return ids, int(ids.max()) + 1 if n else 0
    order = np.lexsort(cols[::-1])  # hash collision: exact (slower) grouping
    stacked = np.stack([c[order] for c in cols], axis=1)
    new = np.r_[True, np.any(stacked[1:] != stacked[:-1], axis=1)]
    ids = np.empty(n, dtype=np.int64)
    ids[order] = np.cumsum(new) - 1
    return ids, int(new.sum())


def weld_positions(positions: np.ndarray) -> np.ndarray:
    """Position id per vertex: vertices with bit-equal coordinates share an id."""
    b = _bits(positions)
    return group_ids(b[:, 0], b[:, 1], b[:, 2])[0]


def uv_topology(indices: np.ndarray, pos_id: np.ndarray, uv: np.ndarray) -> UVTopology:
    """Charts (UV-edge-connected faces) and seam edges for a triangle list."""
    n_faces = len(indices)
    n_half = 3 * n_faces
    # scipy.sparse costs ~0.13 s to import: only here, not in the uv stage's seam count
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    ub = _bits(uv)
    uv_id, n_uv = group_ids(pos_id, ub[:, 0], ub[:, 1])
    del ub
    small = np.int32 if max(len(pos_id), n_uv, n_half) < 2**31 else np.int64  # halves traffic
    pos_id = pos_id.astype(small, copy=False)
    uv_id = uv_id.astype(small, copy=False)
    n_pos = int(pos_id.max()) + 1

    def sides(ids: np.ndarray, n_ids: int) -> tuple[np.ndarray, np.ndarray]:
        """Unordered end pairs min * n + max of the half-edges h = 3 f + e (corner e -> e + 1)."""
        a = np.take(ids, indices).reshape(-1)
        b = np.empty_like(a)  # b[h] = a[next corner of h]
        b[:-1] = a[1:]
        b[2::3] = a[::3]
        same = a == b
        key = np.minimum(a, b).astype(np.int64)
        key *= n_ids
        key += np.maximum(a, b, out=b)
        return key, same

    key, collapsed = sides(pos_id, n_pos)
    collapsed = np.nonzero(collapsed)[0]
    if len(collapsed):  # an edge collapsed in 3D joins nothing: give each a unique key
        key[collapsed] = n_pos * n_pos + np.arange(len(collapsed))
    # a UV vertex implies its position, so the unordered UV pair names the side exactly
    key2 = sides(uv_id, n_uv)[0]
    # equal keys in half-edge order (ties broken by h, as a stable sort would)
    sorted_ = _sort_with_index(key, (n_pos * n_pos + len(collapsed)).bit_length())
    if sorted_ is None:
        order = np.argsort(key, kind="stable")
        ks = key[order]
    else:
        order, ks = sorted_
    del key
    same_key = ks[1:] == ks[:-1]
    triple = np.nonzero(same_key[1:] & same_key[:-1])[0]
    if len(triple):  # non-manifold: sort the sides of those edges by UV pair
        big = np.unique(np.concatenate([triple, triple + 1, triple + 2]))  # whole groups
        order[big] = order[big][np.lexsort((key2[order[big]], ks[big]))]
    k2s = key2[order]
    del key2
    same_uv = k2s[1:] == k2s[:-1]
    del k2s
    same_uv &= same_key
    # CSR with three slots per face: the UV-continuous neighbour across each edge, else itself
    link = np.nonzero(same_uv)[0]
    nbr = np.repeat(np.arange(n_faces, dtype=small), 3)
    nbr[order[link]] = order[link + 1] // 3
    del link
    same_key &= ~same_uv
    cut = np.nonzero(same_key)[0]
    del same_key, same_uv
    kc = ks[cut]
    first = np.ones(len(cut), dtype=bool)
    first[1:] = kc[1:] != kc[:-1]
    h = order[cut[first]].astype(np.int64)  # one entry per seam edge, in key order
    del order, ks, kc, cut  # before the graph: its transpose is the peak of the measure's memory
    graph = csr_matrix(
        (np.ones(n_half), nbr, np.arange(0, n_half + 1, 3, dtype=small)),
        shape=(n_faces, n_faces),
    )
    n_charts, chart_id = connected_components(graph, directed=True, connection="weak")
    del graph, nbr
    corners = indices.reshape(-1)
    nxt = h - h % 3 + (h % 3 + 1) % 3
    return UVTopology(chart_id.astype(np.int64), int(n_charts), corners[h], corners[nxt])


def flipped_faces(area_uv: np.ndarray, chart_id: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Valid faces whose UV orientation opposes their chart's majority (by signed UV area)."""
    signed = np.bincount(chart_id, weights=np.where(valid, area_uv, 0.0))
    positive = signed[chart_id] >= 0
    return valid & ((area_uv < 0) == positive)


def used_vertices(indices: np.ndarray, n_vertices: int) -> np.ndarray:
    """Sorted distinct values of non-negative ints ``indices`` < ``n_vertices`` (np.unique's
    result, by a mask: no sort)."""
    mask = np.zeros(n_vertices, dtype=bool)
    mask[np.asarray(indices).reshape(-1)] = True
    return np.flatnonzero(mask)


def seam_vertex_count(positions: np.ndarray, uv: np.ndarray, indices: np.ndarray) -> int:
    """Seam vertices: UV vertices beyond one per surface point, over the referenced vertices.

    = #distinct (position, u, v) - #distinct positions, positions and UVs compared bit-exactly
    (the one definition of unwrap's summary, its uv_stats and report; docs/unwrap.md).
    """
    used = used_vertices(indices, len(positions))
    if not len(used):
        return 0
    if len(used) == len(positions):  # every vertex is used (the usual case): no copies
        used = slice(None)
    pb, ub = _bits(np.asarray(positions)[used]), _bits(np.asarray(uv)[used])
    point, n_points = group_ids(*(np.ascontiguousarray(c) for c in pb.T))
    # (point id, u, v) is distinct exactly where (position, u, v) is: 3 hashed columns, not 5
    n_uv = group_ids(point, *(np.ascontiguousarray(c) for c in ub.T))[1]
    return int(n_uv - n_points)
