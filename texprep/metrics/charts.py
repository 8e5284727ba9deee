"""UV charts, seams and flipped faces from one index buffer (definitions in docs/metrics.md).

Vertices are identified by value: a *position id* welds equal positions (or comes from a
layout's vmapping) and a *UV vertex* is a (position id, u, v) triple. Two faces are in the same
chart when they share an edge with the same UV vertices at both ends; a seam is an edge shared
by two or more faces in 3D whose sides do not all carry the same UV vertices.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from texprep.geometry.rows import bits, group_rows, stable_order


class UVTopology(NamedTuple):
    """Per-face chart ids and the seam edges (as corner vertex pairs, each edge once)."""

    chart_id: np.ndarray
    n_charts: int
    seam_a: np.ndarray  # vertex index of one end of each seam edge
    seam_b: np.ndarray


def weld_positions(positions: np.ndarray) -> np.ndarray:
    """Position id per vertex: vertices with bit-equal coordinates share an id."""
    b = bits(positions)
    return group_rows(b[:, 0], b[:, 1], b[:, 2]).ids


def _next_corner(h: np.ndarray) -> np.ndarray:
    """The half-edge after h = 3 f + e in its face (corner e + 1, wrapping)."""
    return h - h % 3 + (h % 3 + 1) % 3


def _ends(a: np.ndarray) -> np.ndarray:
    """Per half-edge h = 3 f + e, the value of the corner it runs to (a[next corner of h])."""
    b = np.empty_like(a)
    b[:-1] = a[1:]
    b[2::3] = a[::3]
    return b


def _pair_keys(a: np.ndarray, n_ids: int) -> tuple[np.ndarray, np.ndarray]:
    """Unordered end pairs min * n + max of the half-edges (``a``: the ids of their corners)."""
    b = _ends(a)
    same = a == b
    key = np.minimum(a, b, dtype=np.int64)
    key *= n_ids
    key += np.maximum(a, b, out=b)
    return key, same


def _seam_sides(h: np.ndarray, a: np.ndarray, b: np.ndarray, n_pos: int, uv_key: np.ndarray) -> np.ndarray:
    """The seam edges among half-edges ``h`` (every side of their edges), one half-edge each.

    ``a``, ``b``: position ids of each one's ends; ``uv_key``: its unordered UV pair. Edges in
    position-pair key order, each named by the side before the first change of UV pair along
    its sides in half-edge order (sorted by UV pair on edges of three or more sides), as the
    full sort did; an edge collapsed in 3D is never a seam.
    """
    key = np.minimum(a, b).astype(np.int64)
    key *= n_pos
    key += np.maximum(a, b)
    collapsed = np.flatnonzero(a == b)
    if len(collapsed):  # an edge collapsed in 3D joins nothing: give each a unique key
        key[collapsed] = n_pos * n_pos + np.arange(len(collapsed))
    order, ks = stable_order(key, (n_pos * n_pos + len(collapsed)).bit_length())
    same_key = ks[1:] == ks[:-1]
    triple = np.nonzero(same_key[1:] & same_key[:-1])[0]
    if len(triple):  # non-manifold: sort the sides of those edges by UV pair
        big = np.unique(np.concatenate([triple, triple + 1, triple + 2]))  # whole groups
        order[big] = order[big][np.lexsort((uv_key[order[big]], ks[big]))]
    k2s = uv_key[order]
    same_key &= k2s[1:] != k2s[:-1]
    cut = np.nonzero(same_key)[0]
    kc = ks[cut]
    first = np.ones(len(cut), dtype=bool)
    first[1:] = kc[1:] != kc[:-1]
    return h[order[cut[first]]]


def _components(nbr: np.ndarray, symmetric: bool) -> tuple[int, np.ndarray]:
    """Connected components of the graph with three neighbour slots per node (``nbr``).

    A symmetric graph is its own transpose: scipy's undirected search then runs on it alone
    (faster than connected_components, which validates and transposes first). That
    routine is private, so the public call stays the fallback; the strong components of a
    symmetric graph would be the same but scipy 1.17's search for them hangs on parallel arcs.
    """
    # scipy.sparse is slow to import: only here, not in the uv stage's seam count
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(nbr) // 3
    indptr = np.arange(0, len(nbr) + 1, 3, dtype=nbr.dtype)
    if symmetric:
        labels = np.empty(n, dtype=np.int32)
        try:
            from scipy.sparse.csgraph import _traversal

            count = _traversal._connected_components_undirected(nbr, indptr, nbr[:0], np.zeros_like(indptr), labels)
            return int(count), labels
        except (ImportError, AttributeError, TypeError, ValueError):  # the private routine moved or changed
            pass
    graph = csr_matrix((np.ones(len(nbr)), nbr, indptr), shape=(n, n))
    count, labels = connected_components(graph, directed=True, connection="weak")
    return int(count), labels


def uv_topology(indices: np.ndarray, pos_id: np.ndarray, uv: np.ndarray) -> UVTopology:
    """Charts (UV-edge-connected faces) and seam edges for a triangle list.

    One sort of the half-edges by UV pair finds the links (a UV vertex implies its position, so
    equal UV pairs are equal sides); seams are looked for only among the half-edges that end at
    a position with two or more UV vertices, sorted by position pair as the definition says.
    """
    n_faces = len(indices)
    n_half = 3 * n_faces
    ub = bits(uv)
    uv_id, n_uv, _ = group_rows(pos_id, ub[:, 0], ub[:, 1])
    del ub
    small = np.int32 if max(len(pos_id), n_uv, n_half) < 2**31 else np.int64  # halves traffic
    pos_id = pos_id.astype(small, copy=False)
    uv_id = uv_id.astype(small, copy=False)
    n_pos = int(pos_id.max()) + 1
    key, collapsed = _pair_keys(np.take(uv_id, indices).reshape(-1), n_uv)
    # positions with two or more UV vertices: only half-edges touching one can be a seam's side
    # or collapse in 3D with two UVs; the set holds every side of its edges (same end points)
    pos_of_uv = np.empty(n_uv, dtype=small)
    pos_of_uv[uv_id] = pos_id
    split = np.take((np.bincount(pos_of_uv, minlength=n_pos) > 1)[pos_id], indices).reshape(-1)
    split |= _ends(split)
    near = np.flatnonzero(split)
    del split, pos_of_uv
    corners = indices.reshape(-1)
    a, b = pos_id[corners[near]], pos_id[corners[_next_corner(near)]]
    seam_h = _seam_sides(near, a, b, n_pos, key[near]).astype(np.int64)
    collapsed[near[a == b]] = True
    del a, b, near
    collapsed = np.flatnonzero(collapsed)
    if len(collapsed):  # an edge collapsed in 3D joins nothing: give each a unique key
        key[collapsed] = n_uv * n_uv + np.arange(len(collapsed))
    # equal UV sides in half-edge order: consecutive ones are the same edge of two faces
    order, ks = stable_order(key, (n_uv * n_uv + len(collapsed)).bit_length())
    del key
    same = ks[1:] == ks[:-1]
    del ks
    # symmetric when no UV side has three or more faces (the usual case): see _components
    symmetric = not (same[1:] & same[:-1]).any()
    link = np.nonzero(same)[0]
    del same
    one, other = order[link], order[link + 1]
    del order, link
    # three slots per face: the UV-continuous neighbour across each edge, else itself
    nbr = np.repeat(np.arange(n_faces, dtype=small), 3)
    nbr[one] = other // 3
    if symmetric:
        nbr[other] = one // 3
    del one, other  # before the search: the graph and its labels are the measure's peak
    n_charts, chart_id = _components(nbr, symmetric)
    del nbr
    return UVTopology(chart_id.astype(np.int64), int(n_charts), corners[seam_h], corners[_next_corner(seam_h)])


def flipped_faces(area_uv: np.ndarray, chart_id: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Valid faces whose UV orientation opposes their chart's majority (by signed UV area)."""
    signed = np.bincount(chart_id, weights=area_uv if valid.all() else np.where(valid, area_uv, 0.0))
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
    pb, ub = bits(np.asarray(positions)[used]), bits(np.asarray(uv)[used])
    point, n_points, _ = group_rows(*(np.ascontiguousarray(c) for c in pb.T))
    # (point id, u, v) is distinct exactly where (position, u, v) is: 3 hashed columns, not 5
    n_uv = group_rows(point, *(np.ascontiguousarray(c) for c in ub.T)).count
    return int(n_uv - n_points)
