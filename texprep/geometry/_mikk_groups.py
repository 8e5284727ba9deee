"""MikkTSpace steps 4-5: edge neighbours (BuildNeighborsFast) and vertex groups (Build4RuleGroups).

Corners are numbered f*3+c, which is also the order in which C seeds its groups.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def _sorted_edges(key: np.ndarray, slot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edges sorted by (key, slot): one packed np.sort when it fits in 63 bits (4x argsort's speed)."""
    bits = int(slot.max()).bit_length() if len(slot) else 1
    if int(key.max()).bit_length() + bits <= 63:
        packed = np.sort((key << bits) | slot)
        return packed >> bits, packed & ((1 << bits) - 1)
    order = np.argsort(key, kind="stable")  # slots already increase
    return key[order], slot[order]


def corner_links(cw: np.ndarray, good: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corner pairs at one welded vertex on two faces MikkTSpace makes edge neighbours.

    C pairs an edge with the first unpaired later use (in face order) of opposite winding;
    each pair links corner e of f to the matching corner of g, and corner e+1 likewise.
    """
    faces = np.flatnonzero(good)
    a = cw[faces]
    b = a[:, [1, 2, 0]]
    slot = (faces[:, None] * 3 + np.arange(3)).ravel()
    a, b = a.ravel(), b.ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key, ss = _sorted_edges(lo * (int(cw.max()) + 1) + hi, slot)
    if len(key) < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    fwd = cw.ravel()[ss] < cw.ravel()[ss - ss % 3 + (ss % 3 + 1) % 3]
    start = np.r_[True, key[1:] != key[:-1]]
    run_id = np.cumsum(start) - 1
    run_len = np.bincount(run_id)[run_id]
    i = np.flatnonzero(start & (run_len == 2))  # manifold edges: exactly two uses
    i = i[fwd[i] != fwd[i + 1]]
    sa, sb = [ss[i]], [ss[i + 1]]
    for s in np.flatnonzero(start & (run_len > 2)):  # non-manifold: C's greedy pairing
        pa, pb = _pair_run(ss[s : s + run_len[s]], fwd[s : s + run_len[s]])
        sa.append(pa)
        sb.append(pb)
    sa, sb = np.concatenate(sa), np.concatenate(sb)
    # slot s = f*3+e is the edge corner e -> e+1; its partner runs the other way
    nxt = lambda s: s - s % 3 + (s % 3 + 1) % 3  # noqa: E731
    return np.r_[sa, nxt(sa)], np.r_[nxt(sb), sb]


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


def _components(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    graph = coo_matrix((np.ones(len(src), np.int8), (src, dst)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def build_groups(cw, good, any_, orient) -> tuple[np.ndarray, np.ndarray]:
    """Group id per corner f*3+c (-1: in no group) and each group's orientation.

    A group is what Build4RuleGroups floods from a seed corner: corners at one welded vertex,
    connected through edge neighbours of equal orientation. "Any" triangles (no UV area) join
    the first group that reaches them and take its orientation; that order dependency is
    replayed exactly, in C's seed order, on the few components that contain such triangles.
    """
    n = cw.size
    src, dst = corner_links(cw, good)
    tf, tg = src // 3, dst // 3
    plain = ~any_[tf] & ~any_[tg]
    easy = plain & (orient[tf] == orient[tg])
    member = np.repeat(good & ~any_, 3)
    comp = _components(n, src[easy], dst[easy])
    group = np.where(member, comp, -1)
    n_groups = int(comp.max()) + 1
    orient_now = orient.copy()
    if any_.any():
        cond = ~plain
        sup = _components(n, np.r_[src[easy], src[cond]], np.r_[dst[easy], dst[cond]])
        hard = np.zeros(sup.max() + 1, bool)
        hard[sup[np.repeat(any_, 3)]] = True
        hard_node = hard[sup]
        group[hard_node] = -1
        links = easy | cond
        n_groups = _replay(
            group, hard_node & member, src[links], dst[links], any_, orient_now, n_groups
        )
    g_orient = np.zeros(n_groups, bool)
    used = np.flatnonzero(group >= 0)
    g_orient[group[used]] = orient_now[used // 3]
    return group, g_orient


def _replay(group, seeds, src, dst, any_, orient, next_id) -> int:
    """Build4RuleGroups' flood fill on the components holding "any" triangles, in seed order."""
    inside = seeds[src] | seeds[dst] | any_[src // 3] | any_[dst // 3]
    adj: dict[int, list[int]] = {}
    for s, d in zip(src[inside].tolist(), dst[inside].tolist(), strict=True):
        adj.setdefault(s, []).append(d)
        adj.setdefault(d, []).append(s)
    touched = np.zeros(len(any_), bool)  # "any" triangle already has a corner in some group
    for seed in np.flatnonzero(seeds).tolist():
        if group[seed] >= 0:
            continue
        o = orient[seed // 3]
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
    return next_id
