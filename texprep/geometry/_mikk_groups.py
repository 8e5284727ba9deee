"""MikkTSpace steps 4-5: edge neighbours (BuildNeighborsFast) and vertex groups (Build4RuleGroups).

Corners are numbered f*3+c, which is also the order in which C seeds its groups.

Each corner has at most two neighbours (through the two edges of its face that meet at it), so
the link graph is a set of paths and cycles, one or more per welded vertex: its "fan". Most
vertices have one fan that is one group; that is checked with a vectorised walk around every
fan at once, and only the other vertices go through a general connected-components search.
"""

from __future__ import annotations

import numpy as np


def _nxt(s: np.ndarray) -> np.ndarray:
    """Corner (or edge slot) e+1 of the same face, for corner numbers f*3+e."""
    last = s // 3  # integer division by a constant is fast, % is not
    last *= 3
    last += 2
    out = s + 1
    out -= 3 * (last == s)
    return out


EDGE_CHUNK = 1 << 16  # faces per step of the packed edge keys: temporaries stay in cache
PACK_BITS = 63  # edge, slot and winding packed in one int64 when they fit (else argsort)


def corner_links(cw: np.ndarray, good: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Edge slot pairs (sa, sb) that MikkTSpace makes neighbours, sa before sb in face order.

    ``good`` None means every face is good (not position-degenerate).

    Slot f*3+e is the edge from corner e to corner e+1 of face f. C pairs an edge with the
    first unpaired later use (in face order) of opposite winding; a pair links corner e of f
    to the matching corner of g, and corner e+1 likewise (see ``links``).
    """
    n_v = int(cw.max()) + 1 if cw.size else 1
    all_good = good is None or bool(good.all())
    bits = max(cw.size - 1, 0).bit_length()
    if all_good and cw.size >= 2 and (n_v * n_v - 1).bit_length() + bits + 1 <= PACK_BITS:
        return _packed_links(cw, n_v, bits)
    if all_good:
        a = cw.ravel()
        b = np.empty_like(cw)
        b[:, :2] = cw[:, 1:]
        b[:, 2] = cw[:, 0]
        b = b.ravel()
        slot = np.arange(cw.size, dtype=np.int64)
    else:
        faces = np.flatnonzero(good)
        a = cw[faces]
        b = a[:, [1, 2, 0]].ravel()
        a = a.ravel()
        slot = (faces[:, None] * 3 + np.arange(3)).ravel()
    if len(slot) < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    key = np.minimum(a, b)
    key *= n_v
    key += np.maximum(a, b)
    order = np.argsort(key, kind="stable")  # slots already increase
    key, ss = key[order], slot[order]
    fwd = (a < b)[order]
    eq = key[1:] == key[:-1]
    i = np.flatnonzero(_runs_of_two(eq) & (fwd[:-1] != fwd[1:]))  # of opposite winding
    sa, sb = [ss[i]], [ss[i + 1]]
    for s, e in _longer_runs(eq):  # non-manifold edges: C's greedy pairing, run by run
        pa, pb = _pair_run(ss[s:e], fwd[s:e])
        sa.append(pa)
        sb.append(pb)
    return np.concatenate(sa), np.concatenate(sb)


def _packed_links(cw: np.ndarray, n_v: int, bits: int) -> tuple[np.ndarray, np.ndarray]:
    """corner_links of all-good faces by one sort of (edge, slot, winding) packed in an int64.

    The keys are built a chunk of faces at a time and slots and windings are unpacked only at
    the pairs: each full-size temporary costs its page faults.
    """
    key = np.empty(cw.size, np.int64)
    for lo in range(0, len(cw), EDGE_CHUNK):  # in cache: faster than whole-array passes
        hi = min(lo + EDGE_CHUNK, len(cw))
        a, b = cw[lo:hi].ravel(), cw[lo:hi, [1, 2, 0]].ravel()
        k = key[3 * lo : 3 * hi]
        np.minimum(a, b, out=k)
        k *= n_v
        k += np.maximum(a, b)  # the edge
        k <<= bits
        k |= np.arange(3 * lo, 3 * hi, dtype=np.int64)  # its slot
        k <<= 1
        k |= a < b  # and its winding
    key.sort()
    mask = (1 << bits) - 1
    edge = key >> (bits + 1)
    eq = edge[1:] == edge[:-1]
    del edge
    i = np.flatnonzero(_runs_of_two(eq))
    ka, kb = key[i], key[i + 1]
    opposite = ((ka ^ kb) & 1).astype(bool)  # of opposite winding
    sa, sb = [(ka[opposite] >> 1) & mask], [(kb[opposite] >> 1) & mask]
    for s, e in _longer_runs(eq):  # non-manifold edges: C's greedy pairing, run by run
        run = key[s:e]
        pa, pb = _pair_run((run >> 1) & mask, (run & 1).astype(bool))
        sa.append(pa)
        sb.append(pb)
    if len(sa) == 1:
        return sa[0], sb[0]
    return np.concatenate(sa), np.concatenate(sb)


def _runs_of_two(eq: np.ndarray) -> np.ndarray:
    """Where eq (sorted keys' neighbours equal) starts a run of exactly two equal keys."""
    two = eq.copy()
    two[1:] &= ~eq[:-1]
    two[:-1] &= ~eq[1:]
    return two


def _longer_runs(eq: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of the runs of more than two equal keys."""
    if not (eq[:-1] & eq[1:]).any():
        return []
    start = np.r_[True, ~eq]
    run_id = np.cumsum(start) - 1
    run_len = np.bincount(run_id)[run_id]
    return [(s, s + int(run_len[s])) for s in np.flatnonzero(start & (run_len > 2)).tolist()]


def links(sa: np.ndarray, sb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corner pairs (src, dst) at one welded vertex linked by the edge pairs (sa, sb)."""
    return np.r_[sa, _nxt(sa)], np.r_[_nxt(sb), sb]


def _pair_run(slots: np.ndarray, fwd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    done = np.zeros(len(slots), bool)
    pa, pb = [], []
    for i in range(len(slots)):
        if done[i]:
            continue
        for j in range(i + 1, len(slots)):
            if fwd[j] != fwd[i] and not done[j]:
                done[i] = done[j] = True
                pa.append(slots[i])
                pb.append(slots[j])
                break
    return np.array(pa, np.int64), np.array(pb, np.int64)


def _successors(n: int, sa: np.ndarray, sb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """succ[c]: the corner linked to c through c's outgoing edge (slot c), or n; and has_pred.

    succ has one more entry, succ[n] = n, so a walk that ended stays ended.
    """
    na, nb = _nxt(sa), _nxt(sb)
    succ = np.full(n + 1, n, np.int32 if n < 2**31 - 1 else np.int64)  # int32: faster gathers
    succ[sa] = nb
    succ[sb] = na
    has_pred = np.zeros(n, bool)
    has_pred[na] = True
    has_pred[nb] = True
    return succ, has_pred


def _cut_links(succ, has_pred, sa, sb, n) -> None:
    """Undo what _successors set for the pairs (sa, sb), in place.

    Each slot is in at most one pair and _nxt is a bijection, so every entry set by one of
    these pairs was set by it alone.
    """
    succ[sa] = n
    succ[sb] = n
    has_pred[_nxt(sa)] = False
    has_pred[_nxt(sb)] = False


WALK_MAX = 32  # fans with more corners go to the general search


def _component_roots(cwf: np.ndarray, low: np.ndarray, k: np.ndarray, succ, has_pred):
    """Lowest corner of each corner's connected component; links are c -- succ[c]."""
    single, rest, rest_roots = _fans(cwf, low, k, succ, has_pred)
    roots = low[cwf]
    roots[rest] = rest_roots
    return roots


def _fans(cwf: np.ndarray, low: np.ndarray, k: np.ndarray, succ, has_pred):
    """(single, rest, rest_roots): the welded vertices that are one component (their root is
    their lowest corner), the corners (sorted) at the others and their roots.

    succ is injective and stays at one welded vertex, so the corners of a vertex form paths
    (starting at a corner nothing links to) and cycles. A vertex is one component iff it has
    at most one path start and the walk from there (or from any corner of a cycle) does not
    end before it has seen all k corners of the vertex. ``low`` is each vertex's lowest corner.
    """
    n = len(cwf)
    n_v = len(low)
    heads = np.flatnonzero(~has_pred)
    n_heads = np.bincount(cwf[heads], minlength=n_v)
    start = low.copy()  # any corner of a cycle will do
    start[cwf[heads]] = heads  # the path start where there is exactly one
    single = (n_heads <= 1) & (k <= WALK_MAX)
    # walk all fans at once: a vertex fails if its walk ends (-1 or back at the start) before
    # step k; arrays are shrunk to the vertices still walking when they have halved
    verts = np.flatnonzero(single & (k > 1))
    first = start[verts]
    kv = k[verts]
    cur = first
    alive = len(verts)
    step = 1
    while len(verts):
        cur = succ[cur]
        ended = (cur == n) | (cur == first)
        fail = ended & (kv > step)
        if fail.any():
            single[verts[fail]] = False
            kv = np.where(fail, 0, kv)
        step += 1
        alive = np.count_nonzero(kv > step - 1) if step > 2 else len(verts)
        if alive * 2 <= len(verts):
            keep = kv >= step
            verts, first, kv, cur = verts[keep], first[keep], kv[keep], cur[keep]
        elif step > kv.max():
            break
    rest = np.flatnonzero(~single[cwf])
    return single, rest, _general_roots(rest, succ, n) if len(rest) else rest


def _general_roots(nodes: np.ndarray, succ: np.ndarray, n: int) -> np.ndarray:
    """Lowest corner of the component of each of nodes (sorted; closed under links)."""
    from scipy.sparse import coo_matrix  # imported where needed: most fans never get here
    from scipy.sparse.csgraph import connected_components

    s = succ[nodes]
    e = np.flatnonzero(s < n)
    m = len(nodes)
    to = np.searchsorted(nodes, s[e])  # the position in nodes (no table of n entries)
    graph = coo_matrix((np.ones(len(e), np.int8), (e, to)), shape=(m, m))
    labels = connected_components(graph, directed=False)[1]
    low = np.full(labels.max() + 1, m, np.int64)
    np.minimum.at(low, labels, np.arange(m))
    return nodes[low[labels]]


def _labels(cwf, low, k, single, rest, rest_roots) -> tuple[np.ndarray, np.ndarray]:
    """Component ids numbered by their lowest corner (as scipy's connected_components does),
    and each id's lowest corner; from _fans' answer."""
    n = len(cwf)
    is_root = np.zeros(n, bool)
    is_root[low[single & (k > 0)]] = True
    is_root[rest[rest_roots == rest]] = True
    root_at = np.flatnonzero(is_root)
    ids = np.empty(n, np.int64)  # set (and read) at the roots only
    ids[root_at] = np.arange(len(root_at))
    # one id per single vertex, then per corner from that small table (not from ids)
    per_vertex = ids[np.minimum(low, n - 1)]
    comp = per_vertex[cwf]
    comp[rest] = ids[rest_roots]
    return comp, root_at


def vertex_links(cw: np.ndarray, good: np.ndarray | None = None):
    """What build_groups needs of the welded corners alone: corner_links(cw, good) (sa, sb),
    the lowest corner of each welded vertex, its number of corners, and _successors of all
    the pairs (build_groups cuts the links that are not between equal orientations)."""
    n = cw.size
    cwf = cw.ravel()
    dtype = np.int32 if n < 2**31 - 1 else np.int64  # int32 where it fits: faster arithmetic
    sa, sb = (s.astype(dtype, copy=False) for s in corner_links(cw, good))
    low = np.full(int(cwf.max()) + 1, n, dtype)  # the lowest corner of each welded vertex
    np.minimum.at(low, cwf, np.arange(n, dtype=dtype))
    k = np.bincount(cwf, minlength=len(low))
    return sa, sb, low, k, *_successors(n, sa, sb)


def build_groups(cw, good, any_, orient, links_all_good=None):
    """Group id per corner f*3+c (-1: in no group), each group's orientation and ``mixed``.

    ``mixed``: where every face is good and none is "any", the corners (sorted) at the welded
    vertices that may hold more than one group (the others hold one); else None.

    ``links_all_good``: vertex_links(cw) computed beforehand (as if every face were good); used
    only when every face is good.

    A group is what Build4RuleGroups floods from a seed corner: corners at one welded vertex,
    connected through edge neighbours of equal orientation. "Any" triangles (no UV area) join
    the first group that reaches them and take its orientation; that order dependency is
    replayed exactly, in C's seed order, on the few components that contain such triangles.
    """
    n = cw.size
    cwf = cw.ravel()
    if links_all_good is None or not good.all():
        links_all_good = vertex_links(cw, good)
    sa, sb, low, k, succ, has_pred = links_all_good  # succ, has_pred are changed in place
    fa, fb = sa // 3, sb // 3
    has_any = bool(any_.any())
    easy = orient[fa] == orient[fb]
    if has_any:
        plain = ~any_[fa] & ~any_[fb]
        easy &= plain
    cut = np.flatnonzero(~easy)
    if len(cut):  # the links of the pairs that are not easy (same as _successors of the easy)
        _cut_links(succ, has_pred, sa[cut], sb[cut], n)
    single, mixed, mixed_roots = _fans(cwf, low, k, succ, has_pred)
    comp, comp_root = _labels(cwf, low, k, single, mixed, mixed_roots)
    if has_any or not good.all():
        group = np.where(np.repeat(good & ~any_, 3), comp, -1)  # members only
    else:
        group = comp
    g_orient = orient[comp_root // 3]  # a component without "any" triangles has one orientation
    if has_any:
        member = np.repeat(good & ~any_, 3)
        cond = ~plain
        sup = _component_roots(cwf, low, k, *_successors(n, sa[easy | cond], sb[easy | cond]))
        hard = np.zeros(n, bool)
        hard[sup[np.repeat(any_, 3)]] = True
        hard_node = hard[sup]
        group[hard_node] = -1
        src, dst = links(sa, sb)
        sel = np.r_[easy | cond, easy | cond]
        replayed = _replay(
            group, hard_node & member, src[sel], dst[sel], any_, orient.copy(), len(comp_root)
        )
        g_orient = np.r_[g_orient, np.array(replayed, bool)]
    return group, g_orient, None if has_any or not good.all() else mixed


def _replay(group, seeds, src, dst, any_, orient, next_id) -> list[bool]:
    """Build4RuleGroups' flood fill on the components holding "any" triangles, in seed order.

    Groups get ids from next_id on; returns their orientations.
    """
    inside = seeds[src] | seeds[dst] | any_[src // 3] | any_[dst // 3]
    adj: dict[int, list[int]] = {}
    for s, d in zip(src[inside].tolist(), dst[inside].tolist(), strict=True):
        adj.setdefault(s, []).append(d)
        adj.setdefault(d, []).append(s)
    orients: list[bool] = []
    touched = np.zeros(len(any_), bool)  # "any" triangle already has a corner in some group
    for seed in np.flatnonzero(seeds).tolist():
        if group[seed] >= 0:
            continue
        o = orient[seed // 3]
        orients.append(bool(o))
        group[seed] = next_id
        stack = [seed]
        while stack:
            for m in adj.get(stack.pop(), ()):
                t = m // 3
                if group[m] >= 0:
                    continue
                if any_[t] and not touched[t]:
                    orient[t] = o  # the first group to reach it decides its orientation
                    touched[t] = True
                if orient[t] != o:
                    continue
                group[m] = next_id
                stack.append(m)
        next_id += 1
    return orients
