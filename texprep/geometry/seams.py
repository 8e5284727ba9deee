"""Seam splitting: turn per-corner UVs into output vertices, split only where UVs disagree."""

from __future__ import annotations

import numpy as np


def weld_corners(
    corner_uv: np.ndarray,
    indices: np.ndarray,
    *,
    chart: np.ndarray | None = None,
    unique: np.ndarray | None = None,
    tol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weld face corners that share a source vertex, a chart and a UV (within ``tol``).

    ``corner_uv`` is (F, 3, 2), ``indices`` (F, 3) source indices, ``chart`` an optional (F,)
    chart id (corners of different charts never weld), ``unique`` an optional (F, 3) mask of
    corners that always get a vertex of their own (pole corners).

    Returns ``(uv, out_indices, vmapping)``. Output vertices come in a stable order: one per
    referenced source vertex (in source order), then the extra vertices the seams needed.
    """
    idx = np.asarray(indices, dtype=np.int64)
    cuv = np.asarray(corner_uv, dtype=np.float64)
    if cuv.shape != idx.shape + (2,):
        raise ValueError(f"corner_uv must have shape ({len(idx)}, 3, 2), got {cuv.shape}")
    grp = None if chart is None else np.repeat(np.asarray(chart, np.int64), 3)
    free = None if unique is None else ~np.asarray(unique, bool).ravel()
    uv, out, vmap = weld_flat(cuv[..., 0].ravel(), cuv[..., 1].ravel(), idx.ravel(), grp, free, tol)
    return uv, out.reshape(-1, 3), vmap


def weld_flat(u, v, src, grp=None, free=None, tol: float = 1e-12):
    """weld_corners on flat per-corner arrays in any corner order; returns flat out indices."""
    n_src = int(src.max()) + 1 if len(src) else 0
    # one eligible corner represents each source vertex; which one wins does not matter
    rep = np.full(n_src, -1, np.int64)
    if free is None:
        rep[src] = np.arange(len(src))
    else:
        cand = np.flatnonzero(free)
        rep[src[cand]] = cand
    r = rep[src]
    rr = np.where(r >= 0, r, 0)
    same = (r >= 0) & (np.abs(u - u[rr]) <= tol) & (np.abs(v - v[rr]) <= tol)
    if grp is not None:
        same &= grp == grp[rr]
    if free is not None:
        same &= free
    ch = np.flatnonzero(~same)
    safe = np.maximum(rep, 0)
    base = np.stack([u[safe], v[safe]], axis=1)
    return weld_changed(
        base,
        src,
        ch,
        u[ch],
        v[ch],
        None if grp is None else grp[ch],
        None if free is None else free[ch],
        tol,
        base_grp=None if grp is None else grp[safe],
    )


def weld_changed(
    base_uv,
    src,
    changed,
    cu,
    cv,
    cgrp=None,
    cfree=None,
    tol: float = 1e-12,
    *,
    base_grp=None,
    src_counts=None,
):
    """Weld when every corner has its source vertex's ``base_uv`` except the ``changed`` ones.

    ``changed`` are flat corner indices with their own UVs ``cu, cv``, optional charts ``cgrp``
    (the base is chart ``base_grp``, default 0) and ``cfree`` (False: a vertex of its own).
    The fast path of the projections: only the seam and pole corners are ever compared.
    ``src_counts`` (corners per source vertex) may be passed in when already known.
    """
    n_src = len(base_uv)
    changed = np.asarray(changed, np.int64)
    cs = src[changed]
    g = np.zeros(len(changed), np.int64) if cgrp is None else np.asarray(cgrp, np.int64)
    bg = 0 if base_grp is None else base_grp[cs]
    keep = (np.abs(cu - base_uv[cs, 0]) <= tol) & (np.abs(cv - base_uv[cs, 1]) <= tol) & (g == bg)
    if cfree is not None:
        keep &= cfree
    drop = ~keep
    changed, cs, cu, cv, g = changed[drop], cs[drop], cu[drop], cv[drop], g[drop]
    free = np.ones(len(changed), bool) if cfree is None else np.asarray(cfree, bool)[drop]

    counts = np.bincount(src, minlength=n_src) if src_counts is None else src_counts
    has = counts > np.bincount(cs, minlength=n_src)
    primary = np.flatnonzero(has)
    # every source vertex kept its place (the usual case): out starts as a plain copy of src
    out = src.copy() if len(primary) == n_src else (np.cumsum(has) - 1)[src]

    # seam corners weld among themselves after a lexicographic sort
    rest = np.flatnonzero(free)
    rest = rest[np.lexsort((cv[rest], cu[rest], g[rest], cs[rest]))]
    new = np.ones(len(rest), bool)
    if len(rest) > 1:
        a, b = rest[1:], rest[:-1]
        new[1:] = (
            (cs[a] != cs[b])
            | (g[a] != g[b])
            | (np.abs(cu[a] - cu[b]) > tol)
            | (np.abs(cv[a] - cv[b]) > tol)
        )
    out[changed[rest]] = len(primary) + np.cumsum(new) - 1
    firsts = rest[new]
    lone = np.flatnonzero(~free)
    out[changed[lone]] = len(primary) + len(firsts) + np.arange(len(lone))

    pick = np.concatenate([firsts, lone])
    n = len(primary)
    uv = np.empty((n + len(pick), 2))  # filled in place: one copy of the base, not two
    uv[:n] = base_uv if n == n_src else base_uv[primary]
    uv[n:, 0], uv[n:, 1] = cu[pick], cv[pick]
    return uv, out, np.concatenate([primary, cs[pick]])


def weld_groups(idx: np.ndarray, group: np.ndarray, n_src: int):
    """weld_flat's vertices when a corner's UV is a function of (source vertex, face group) alone.

    ``idx`` (F, 3) source indices, ``group`` (F,) small non-negative ids (box charts). Equal
    (vertex, group) corners have bit-equal UVs and different groups never weld, so the vertices
    are the distinct (vertex, group) pairs: no per-corner UVs are compared or even computed.
    Same result as weld_flat on corner-major corners (k F + f): a vertex's own copy takes the
    group of its last corner in that order, the other pairs follow sorted by (vertex, group).

    Returns ``(primary, primary_group, extra, extra_group, out)``: the used vertices and their
    groups, the extra copies' vertices and groups, and (F, 3) output indices.
    """
    rep = np.zeros(n_src, group.dtype)
    used = np.zeros(n_src, bool)
    for k in range(3):  # corner-major order: corner 2 of the last face writes last, as in weld_flat
        rep[idx[:, k]] = group
        used[idx[:, k]] = True
    split = np.flatnonzero(rep[idx] != group[:, None])  # face-major corner ids 3 f + k
    n_groups = int(group.max()) + 1 if len(group) else 1
    key = idx.reshape(-1)[split] * n_groups + group[split // 3]
    pairs, rank = np.unique(key, return_inverse=True)
    primary = np.flatnonzero(used)
    out = idx.copy() if len(primary) == n_src else (np.cumsum(used) - 1)[idx]
    out.reshape(-1)[split] = len(primary) + rank
    return primary, rep[primary], pairs // n_groups, pairs % n_groups, out
