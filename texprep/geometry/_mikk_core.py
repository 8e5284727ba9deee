"""MikkTSpace (genTangSpaceDefault) on an indexed triangle list, vectorised; see docs/tangents.md."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from texprep.geometry._mikk_groups import build_groups, vertex_links
from texprep.geometry._mikk_tri import FLT_MIN, dot32, tri_info, weld_ids


def _project32(v: np.ndarray, n: np.ndarray, negate: bool = False) -> np.ndarray:
    """C's project-and-normalise, float32: v - (n.v) n, normalised unless it is ~0.

    With negate, the result for -v (exactly the negated result for v: IEEE negation is exact).
    """
    out = n * dot32(n, v)
    np.subtract(v, out, out=out)
    len2 = dot32(out, out)
    # |x| > FLT_MIN for some component (C's VNotZero) holds where len2 > 0: a component that
    # small squares to 0. Only where len2 is not > 0 the components are checked themselves.
    nz = len2 > 0
    check = np.flatnonzero(~nz)
    if len(check):
        nz[check] = (np.abs(out[:, check]) > FLT_MIN).any(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.float32(1) / np.sqrt(len2)
    if len(check):
        scale[check] = np.where(nz[check], scale[check], np.float32(1))
    if negate:
        np.negative(scale, out=scale)  # (-s) v == -(s v) exactly
    out *= scale
    return out


def _safe_normalize(v: np.ndarray) -> np.ndarray:
    """Rows of (G, 3) normalised where C's VNotZero holds, else left as they are."""
    nz = (np.abs(v) > FLT_MIN).any(1)
    length = np.sqrt(np.einsum("ij,ij->i", v, v))
    return np.where(nz[:, None], v / np.where(nz, length, 1.0)[:, None], v)


CHUNK = 1 << 15  # faces per pass of the float32 work: its temporaries stay in cache


def _face_pass(table: np.ndarray, idx: np.ndarray):
    """Per-face work, chunk by chunk: InitTriInfo flags and EvalTspace's corner weights.

    Returns good, any, orient (F,) and ``weights`` (corner, xyz, F) float32: each corner's
    angle times its projected dP/du (0 for corners of "any" and degenerate triangles).
    """
    n_f = len(idx)
    comps = np.ascontiguousarray(table.T)  # (attribute, vertex)
    idx_t = np.ascontiguousarray(idx.T)
    good, any_, orient = (np.empty(n_f, bool) for _ in range(3))
    weights = np.empty((3, 3, n_f), np.float32)
    buf = np.empty((8, 3, min(CHUNK, n_f)), np.float32)
    for lo in range(0, n_f, CHUNK):
        hi = min(n_f, lo + CHUNK)
        ic = idx_t[:, lo:hi]
        g = buf[:, :, : hi - lo]
        for k in range(8):
            np.take(comps[k], ic, out=g[k])
        p, n = g[0:3], g[3:6]  # (xyz, corner, face)
        info = tri_info(p, g[6:8])
        good[lo:hi], any_[lo:hi], orient[lo:hi] = info.good, info.any, info.orient
        _corner_weights(p, n, info, weights[:, :, lo:hi])
    return good, any_, orient, weights


def _corner_weights(p, n, info, out) -> None:
    """EvalTspace per corner: the corner angle (between the edges projected on the tangent
    plane) times the projected dP/du, float32 like C; into out (corner, xyz, face)."""
    skip = np.flatnonzero(info.any | ~info.good)
    e12 = p[:, 2] - p[:, 1]
    # corner c: edges to corner c+2 and c+1, as multiples of d1 = p1-p0, d2 = p2-p0, e12 = p2-p1
    d1, d2 = info.d1, info.d2
    edges = ((d2, False, d1, False), (d1, True, e12, False), (e12, True, d2, True))
    for c in range(3):
        nc = n[:, c]
        ea, na, eb, nb = edges[c]
        cos = dot32(_project32(ea, nc, na), _project32(eb, nc, nb))
        np.clip(cos, -1, 1, out=cos)  # a sliver's cosine rounds to 1: weight exactly 0
        angle = np.arccos(cos, out=cos)
        angle[skip] = 0
        os = _project32(info.os, nc)
        np.multiply(os, angle, out=out[c])


def _eval_tspace(weights: np.ndarray, group: np.ndarray, n_g: int) -> np.ndarray:
    """EvalTspace: the sum of the members' weights per group, normalised (float64 sums)."""
    acc = np.zeros((3, n_g + 1))
    group_t = group.reshape(-1, 3).T  # (corner, face)
    for c in range(3):
        g = np.where(group_t[c] >= 0, group_t[c], n_g)  # bin n_g collects the non-members
        for k in range(3):
            acc[k] += np.bincount(g, weights[c, k], minlength=n_g + 1)
    return _safe_normalize(np.ascontiguousarray(acc[:, :n_g].T))


THREAD_MIN_FACES = 1 << 16  # smaller meshes run on one thread (same result)


def _welded(attrs: np.ndarray, idx: np.ndarray):
    """Welded corner ids (F, 3) and vertex_links of them (assuming every face is good)."""
    cw = weld_ids(attrs)[idx]
    return cw, vertex_links(cw)


def mikk_spaces(positions, normals, uvs, indices) -> tuple[np.ndarray, np.ndarray]:
    """MikkTSpace as a table of spaces and a row of it per corner.

    Returns ``table`` (G + 1, 4) float64 (tangent xyz, raw w; the last row is the default
    (1, 0, 0, -1) of corners no group reached) and ``src`` (F, 3): the group each corner got
    its tangent from, -1 for the default. ``table[src]`` is what the reference returns.
    """
    src, _, make_table = mikk_stages(positions, normals, uvs, indices)
    return make_table(), src


def mikk_stages(positions, normals, uvs, indices):
    """mikk_spaces in two steps: (src, g_orient, make_table), make_table() giving the table.

    g_orient (G,) is each group's orientation (table[:G, 3] is +1 where it is True); the
    tangent sums left to make_table can run on another thread (src is not shared with it).
    """
    idx = np.asarray(indices, np.int64).reshape(-1, 3)
    n_f = len(idx)
    if n_f == 0:
        table0 = np.array([[1.0, 0.0, 0.0, -1.0]])
        return np.full((0, 3), -1, np.int64), np.zeros(0, bool), lambda: table0
    # the reference consumes float32: weld on those values
    attrs = np.concatenate(
        [
            np.asarray(a, np.float32).reshape(-1, k)
            for a, k in ((positions, 3), (normals, 3), (uvs, 2))
        ],
        axis=1,
    )
    if n_f >= THREAD_MIN_FACES:  # the integer welding and edge pairing on a second thread
        with ThreadPoolExecutor(1) as pool:
            welded = pool.submit(_welded, attrs, idx)
            good, any_, orient, weights = _face_pass(attrs, idx)
            cw, links_all_good = welded.result()
    else:
        cw, links_all_good = _welded(attrs, idx)
        good, any_, orient, weights = _face_pass(attrs, idx)
    group, g_orient = build_groups(cw, good, any_, orient, links_all_good)
    n_g = len(g_orient)

    def make_table() -> np.ndarray:
        table = np.empty((n_g + 1, 4))
        table[:n_g, :3] = _eval_tspace(weights, group, n_g)
        table[:n_g, 3] = np.where(g_orient, 1.0, -1.0)
        table[n_g] = [1.0, 0.0, 0.0, -1.0]
        return table

    src = group.reshape(n_f, 3)
    if not good.all():  # the epilogue changes src; make_table needs the groups before it
        src = src.copy()
        _degen_epilogue(src, cw, good)
    return src, g_orient, make_table


def mikk_corners(positions, normals, uvs, indices) -> tuple[np.ndarray, np.ndarray]:
    """Tangents (F, 3, 4) as the reference returns them, and a source id per corner (F, 3).

    Corners with the same source id got their tangent from the same MikkTSpace group
    (-1: the default tangent (1, 0, 0, -1) of corners no group reached).
    """
    table, src = mikk_spaces(positions, normals, uvs, indices)
    return np.take(table, src, axis=0, mode="wrap"), src  # -1: the last row, the default


def _degen_epilogue(src: np.ndarray, cw: np.ndarray, good: np.ndarray) -> None:
    """Position-degenerate triangles copy the space of the first good corner of the same vertex."""
    if good.all() or not good.any():
        return
    bad_c = np.flatnonzero(np.repeat(~good, 3))
    key = cw.ravel()[bad_c]
    wanted = np.zeros(int(cw.max()) + 1, bool)
    wanted[key] = True
    good_c = np.flatnonzero(np.repeat(good, 3))
    good_c = good_c[wanted[cw.ravel()[good_c]]]  # good corners at vertices a bad one needs
    ids, first = np.unique(cw.ravel()[good_c], return_index=True)
    if not len(ids):
        return
    pos = np.minimum(np.searchsorted(ids, key), len(ids) - 1)
    found = ids[pos] == key
    dst, from_c = bad_c[found], good_c[first[pos[found]]]
    src.ravel()[dst] = src.ravel()[from_c]
