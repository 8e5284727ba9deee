"""MikkTSpace (genTangSpaceDefault) on an indexed triangle list, vectorised; see docs/tangents.md."""

from __future__ import annotations

import numpy as np

from texprep.geometry._mikk_groups import build_groups
from texprep.geometry._mikk_tri import FLT_MIN, dot32, tri_info, weld_ids


def _project32(v: np.ndarray, n: np.ndarray) -> np.ndarray:
    """C's project-and-normalise, float32: v - (n.v) n, normalised unless it is ~0."""
    v = v - dot32(n, v) * n
    nz = (np.abs(v) > FLT_MIN).any(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(nz, (np.float32(1) / np.sqrt(dot32(v, v))) * v, v)


def _corner_weights(p, n, os, c: int) -> tuple[np.ndarray, np.ndarray]:
    """EvalTspace for corner c of every face: projected dP/du and the corner angle (float32)."""
    v1 = _project32(p[:, (c + 2) % 3] - p[:, c], n)
    v2 = _project32(p[:, (c + 1) % 3] - p[:, c], n)
    cos = np.clip(dot32(v1, v2), -1, 1)  # a sliver's cosine rounds to 1: weight exactly 0
    return _project32(os, n), np.arccos(cos)


def _safe_normalize(v: np.ndarray) -> np.ndarray:
    """Rows of (G, 3) normalised where C's VNotZero holds, else left as they are."""
    nz = (np.abs(v) > FLT_MIN).any(1)
    length = np.sqrt(np.einsum("ij,ij->i", v, v))
    return np.where(nz[:, None], v / np.where(nz, length, 1.0)[:, None], v)


def mikk_corners(positions, normals, uvs, indices) -> tuple[np.ndarray, np.ndarray]:
    """Tangents (F, 3, 4) as the reference returns them, and a source id per corner (F, 3).

    Corners with the same source id got their tangent from the same MikkTSpace group
    (-1: the default tangent (1, 0, 0, -1) of corners no group reached).
    """
    idx = np.asarray(indices, np.int64).reshape(-1, 3)
    pos = np.asarray(positions, np.float32)  # the reference consumes float32: weld on those values
    nrm = np.asarray(normals, np.float32)
    uv = np.asarray(uvs, np.float32)
    n_f = len(idx)
    out = np.zeros((n_f, 3, 4))
    out[..., 0], out[..., 3] = 1.0, -1.0
    src = np.full((n_f, 3), -1, np.int64)
    if n_f == 0:
        return out, src
    cw = weld_ids(np.concatenate([pos, nrm, uv], axis=1))[idx]
    idx_t = np.ascontiguousarray(idx.T)
    p = np.ascontiguousarray(pos.T)[:, idx_t]  # (xyz, corner, face)
    n = np.ascontiguousarray(nrm.T)[:, idx_t]
    info = tri_info(p, np.ascontiguousarray(uv.T)[:, idx_t])
    group, g_orient = build_groups(cw, info.good, info.any, info.orient)
    n_g = len(g_orient)
    group_t = group.reshape(n_f, 3).T  # (corner, face)

    # EvalTspace: angle-weighted sum of the members' projected dP/du over each group
    acc = np.zeros((n_g + 1, 3))
    skip = info.any | ~info.good
    for c in range(3):
        g = np.where(group_t[c] >= 0, group_t[c], n_g)  # bin n_g collects the non-members
        os, angle = _corner_weights(p, n[:, c], info.os, c)
        angle[skip] = 0
        for k in range(3):
            acc[:, k] += np.bincount(g, angle * os[k], minlength=n_g + 1)
    acc = _safe_normalize(acc[:n_g])

    inside = group >= 0
    flat = out.reshape(-1, 4)
    flat[inside, :3] = acc[group[inside]]
    flat[inside, 3] = np.where(g_orient[group[inside]], 1.0, -1.0)
    src.ravel()[inside] = group[inside]
    _degen_epilogue(out, src, cw, info.good)
    return out, src


def _degen_epilogue(out: np.ndarray, src: np.ndarray, cw: np.ndarray, good: np.ndarray) -> None:
    """Position-degenerate triangles copy the space of the first good corner of the same vertex."""
    if good.all() or not good.any():
        return
    good_c = np.flatnonzero(np.repeat(good, 3))
    ids, first = np.unique(cw.ravel()[good_c], return_index=True)
    bad_c = np.flatnonzero(np.repeat(~good, 3))
    key = cw.ravel()[bad_c]
    pos = np.minimum(np.searchsorted(ids, key), len(ids) - 1)
    found = ids[pos] == key
    dst, from_c = bad_c[found], good_c[first[pos[found]]]
    out.reshape(-1, 4)[dst] = out.reshape(-1, 4)[from_c]
    src.ravel()[dst] = src.ravel()[from_c]
