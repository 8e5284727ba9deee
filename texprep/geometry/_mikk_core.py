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
    check = () if nz.all() else np.flatnonzero(~nz)
    if len(check):
        nz[check] = (np.abs(out[:, check]) > FLT_MIN).any(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.divide(np.float32(1), np.sqrt(len2, out=len2), out=len2)  # in place
    if len(check):
        scale[check] = np.where(nz[check], scale[check], np.float32(1))
    if negate:
        np.negative(scale, out=scale)  # (-s) v == -(s v) exactly
    out *= scale
    return out


def _safe_normalize(v: np.ndarray) -> np.ndarray:
    """Rows of (G, 3) normalised where C's VNotZero holds, else left as they are."""
    big = np.abs(v) > FLT_MIN
    nz = big[:, 0] | big[:, 1] | big[:, 2]  # any(1) over 3 columns is slower
    length = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.where(nz, length, 1.0)[:, None]  # v / 1.0 is v, bit for bit (NaN kept too)


CHUNK = 1 << 15  # faces per pass of the float32 work: its temporaries stay in cache


def _face_pass(comps: np.ndarray, idx: np.ndarray):
    """Per-face work on attribute rows comps (8, N), chunk by chunk: InitTriInfo flags and
    EvalTspace's corner weights.

    Returns good, any, orient (F,) and ``weights`` (corner, xyz, F) float32: each corner's
    angle times its projected dP/du (0 for corners of "any" and degenerate triangles).
    """
    n_f = len(idx)
    n_v = comps.shape[1]  # idx lies in [0, n_v) (mikk_stages checks): the gathers may clip
    idx_t = np.ascontiguousarray(idx.T, np.int32 if n_v < 2**31 else np.int64)
    good, any_, orient = (np.empty(n_f, bool) for _ in range(3))
    weights = np.empty((3, 3, n_f), np.float32)
    buf = np.empty((8, 3, min(CHUNK, n_f)), np.float32)
    for lo in range(0, n_f, CHUNK):
        hi = min(n_f, lo + CHUNK)
        ic = idx_t[:, lo:hi]
        g = buf[:, :, : hi - lo]
        for k in range(8):
            np.take(comps[k], ic, out=g[k], mode="clip")  # in range (checked): faster than "raise"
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
    group_t = np.ascontiguousarray(group.reshape(-1, 3).T)  # (corner, face)
    members = bool(group_t.min(initial=0) >= 0)  # every corner in a group: no remapping
    for c in range(3):
        g = group_t[c] if members else np.where(group_t[c] >= 0, group_t[c], n_g)  # bin n_g: the rest
        for k in range(3):
            acc[k] += np.bincount(g, weights[c, k], minlength=n_g + 1)
    return _safe_normalize(np.ascontiguousarray(acc[:, :n_g].T))


THREAD_MIN_FACES = 1 << 16  # smaller meshes run on one thread (same result)


def _welded(attrs: np.ndarray, idx: np.ndarray):
    """Welded corner ids (F, 3) and vertex_links of them (assuming every face is good)."""
    ids = weld_ids(attrs)  # attribute rows (8, N)
    identity = bool((ids == np.arange(len(ids))).all())  # no two rows equal: the common case
    cw = idx if identity else ids[idx]
    return cw, vertex_links(cw), identity


def mikk_spaces(positions, normals, uvs, indices) -> tuple[np.ndarray, np.ndarray]:
    """MikkTSpace as a table of spaces and a row of it per corner.

    Returns ``table`` (G + 1, 4) float64 (tangent xyz, raw w; the last row is the default
    (1, 0, 0, -1) of corners no group reached) and ``src`` (F, 3): the group each corner got
    its tangent from, -1 for the default. ``table[src]`` is what the reference returns.
    """
    src, _, make_table, _ = mikk_stages(positions, normals, uvs, indices)
    return make_table(), src


def mikk_stages(positions, normals, uvs, indices):
    """mikk_spaces in two steps: (src, g_orient, make_table, mixed), make_table() giving the
    table.

    g_orient (G,) is each group's orientation (table[:G, 3] is +1 where it is True); the
    tangent sums left to make_table can run on another thread (src is not shared with it).
    ``mixed`` is None or (corners, some): the corners (sorted) at the input vertices that may
    have corners of more than one src (at every other vertex all corners have one), and some
    corner of each input vertex (-1: unused); known where the weld changes nothing and the
    groups are plain (no degenerate or "any" faces).
    """
    idx = np.asarray(indices, np.int64).reshape(-1, 3)
    n_f = len(idx)
    if n_f == 0:
        table0 = np.array([[1.0, 0.0, 0.0, -1.0]])
        return np.full((0, 3), -1, np.int64), np.zeros(0, bool), lambda: table0, None
    # the reference consumes float32: weld on those values; (attribute, vertex) rows
    attrs = np.empty((8, len(np.asarray(positions).reshape(-1, 3))), np.float32)
    for lo, a, k in ((0, positions, 3), (3, normals, 3), (6, uvs, 2)):
        attrs[lo : lo + k] = np.asarray(a).reshape(-1, k).T
    if idx.min() < 0 or idx.max() >= attrs.shape[1]:  # checked once, here
        raise IndexError(f"face indices must lie in [0, {attrs.shape[1]})")
    if n_f >= THREAD_MIN_FACES:  # the integer welding and edge pairing on a second thread
        with ThreadPoolExecutor(1) as pool:
            welded = pool.submit(_welded, attrs, idx)
            good, any_, orient, weights = _face_pass(attrs, idx)
            cw, links_all_good, identity = welded.result()
    else:
        cw, links_all_good, identity = _welded(attrs, idx)
        good, any_, orient, weights = _face_pass(attrs, idx)
    group, g_orient, mixed = build_groups(cw, good, any_, orient, links_all_good)
    if mixed is not None and identity:  # welded vertices are the input's
        low, k = links_all_good[2:4]
        some = np.full(attrs.shape[1], -1, np.int64)
        some[: len(low)] = np.where(k > 0, low, -1)
        mixed = (mixed, some)
    else:
        mixed = None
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
    return src, g_orient, make_table, mixed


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
