"""Flatten charts: least-squares conformal maps of many charts in one sparse solve, and the
per-face stretch that decides whether a chart is good enough (formulas in docs/atlas.md).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from texprep.geometry.atlas_mesh import ChartMesh, group_extreme, sorted_unique, stable_argsort

SPLIT_FACES = 20_000  # above this many faces the parts are solved in two threads
PART_FACES = 2_500  # charts are solved in systems of about this many faces


def lscm(cm: ChartMesh, faces: np.ndarray, label: np.ndarray) -> np.ndarray:
    """Per-corner UVs (len(faces), 3, 2) of the charts ``label[faces]``, by LSCM (Levy 2002).

    Each chart pins the two vertices farthest apart along its main in-plane direction at their
    orthographic projection, so the solution has the chart's true size and orientation. The
    charts form block-diagonal least-squares systems solved with SuperLU in parts of about
    PART_FACES faces (whole charts, cut by chart id), above SPLIT_FACES faces in two threads. A
    chart's solution does not depend on the other charts of its system (the same bytes as one
    system, tested), so neither the parts nor the cores change the result; SuperLU's ordering
    costs less on small systems.
    """
    lab = label[faces]
    order = stable_argsort(lab)
    sorted_lab = lab[order]
    n_parts = max(round(len(faces) / PART_FACES), 1)
    cuts = np.searchsorted(sorted_lab, sorted_lab[len(order) * np.arange(1, n_parts) // n_parts])
    cuts = sorted_unique(cuts[cuts > 0])  # a part starts at a chart's first face
    if not len(cuts):
        return _lscm(cm, faces, label)
    parts = np.split(order, cuts)

    def solve(idx: np.ndarray) -> np.ndarray:
        return _lscm(cm, faces[idx], label)

    if len(faces) > SPLIT_FACES:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(2) as pool:  # SuperLU releases the GIL
            solved = list(pool.map(solve, parts))
    else:
        solved = [solve(idx) for idx in parts]
    out = np.empty((len(faces), 3, 2))
    for idx, part in zip(parts, solved, strict=True):
        out[idx] = part
    return out


def _lscm(cm: ChartMesh, faces: np.ndarray, label: np.ndarray) -> np.ndarray:
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    tri = cm.tri[faces]
    lab = label[faces]
    n_pos = len(cm.P)
    key = lab[:, None].astype(np.int64) * n_pos + tri
    uniq, inverse = np.unique(key.reshape(-1), return_inverse=True)
    cv = inverse.reshape(-1, 3)  # chart vertex of each corner
    nv = len(uniq)
    vchart = uniq // n_pos  # sorted: chart ids by a running count
    starts = np.r_[True, vchart[1:] != vchart[:-1]]
    charts = vchart[starts]
    vchart = np.cumsum(starts) - 1
    vpos = cm.P[uniq % n_pos]
    root = np.sqrt(cm.area[faces])[:, None]
    a, b = cm.gx[faces] * root, cm.gy[faces] * root  # Cauchy-Riemann residuals weighted by area
    m = len(faces)
    r0 = np.repeat(2 * np.arange(m), 3)
    rows = np.concatenate([r0, r0, r0 + 1, r0 + 1])
    cols = np.concatenate([cv.ravel(), cv.ravel() + nv, cv.ravel(), cv.ravel() + nv])
    vals = np.concatenate([a.ravel(), -b.ravel(), b.ravel(), a.ravel()])
    M = sp.csr_matrix((vals, (rows, cols)), shape=(2 * m, 2 * nv))
    u_axis, v_axis = _chart_axes(cm, faces, np.searchsorted(charts, lab), len(charts))
    pu = np.einsum("ij,ij->i", vpos, u_axis[vchart])
    pv = np.einsum("ij,ij->i", vpos, v_axis[vchart])
    n_charts = len(charts)  # pins: each chart's vertices of least and of largest pu
    pins = np.concatenate([group_extreme(pu, vchart, n_charts), group_extreme(pu, vchart, n_charts, largest=True)])
    pinned = np.zeros(2 * nv, dtype=bool)
    pinned[pins] = pinned[pins + nv] = True
    x = np.zeros(2 * nv)
    x[pins], x[pins + nv] = pu[pins], pv[pins]
    free = ~pinned
    Mf, Mp = M[:, free], M[:, pinned]
    rhs = -(Mf.T @ (Mp @ x[pinned]))
    normal = (Mf.T @ Mf).tocsr()  # exactly symmetric (the same products summed in the same order),
    normal = sp.csc_matrix((normal.data, normal.indices, normal.indptr), shape=normal.shape)  # so CSR is sorted CSC
    x[free] = spsolve(normal, rhs, permc_spec="MMD_AT_PLUS_A")
    uv = np.stack([x[:nv], x[nv:]], 1)
    return uv[cv]


def area_normals(cm: ChartMesh, faces: np.ndarray, lab: np.ndarray, k: int) -> np.ndarray:
    """Per chart, the sum of its faces' normals times their areas (k, 3)."""
    w = cm.normal[faces] * cm.area[faces][:, None]
    return np.stack([np.bincount(lab, w[:, d], k) for d in range(3)], 1)


def _chart_axes(cm: ChartMesh, faces: np.ndarray, lab: np.ndarray, k: int):
    """Two orthonormal in-plane axes per chart, around its area-weighted mean normal."""
    n = area_normals(cm, faces, lab, k)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    ref = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(n, ref)
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-300)
    return u, np.cross(n, u)


class FaceStretch(NamedTuple):
    """Per face, at the UVs' own scale: signed UV area, the L2 integrand and 1 / sigma_min."""

    uv_area: np.ndarray  # det(J) * A3: signed
    energy: np.ndarray  # A3 * (1/s1^2 + 1/s2^2) / 2 (0 on unusable faces)
    inv_smin: np.ndarray  # 1 / s2, the largest stretch of a texel onto the surface


def face_stretch(cm: ChartMesh, faces: np.ndarray, cuv: np.ndarray) -> FaceStretch:
    """Singular values s1 >= s2 of J (surface -> UV) of ``faces`` with corner UVs ``cuv``."""
    du, dv = cuv[:, :, 0], cuv[:, :, 1]
    gx, gy = cm.gx[faces], cm.gy[faces]
    j0 = np.einsum("ij,ij->i", gx, du)
    j1 = np.einsum("ij,ij->i", gy, du)
    j2 = np.einsum("ij,ij->i", gx, dv)
    j3 = np.einsum("ij,ij->i", gy, dv)
    det = j0 * j3 - j1 * j2
    fro = j0 * j0 + j1 * j1 + j2 * j2 + j3 * j3
    disc = np.sqrt(np.maximum(fro * fro - 4.0 * det * det, 0.0))
    s1sq = np.maximum(0.5 * (fro + disc), 1e-300)
    s2sq = np.maximum(0.5 * (fro - disc), 1e-300)
    good = cm.good[faces]
    a3 = np.where(good, cm.area[faces], 0.0)
    energy = a3 * 0.5 * (1.0 / s1sq + 1.0 / s2sq)
    inv_smin = np.where(good, 1.0 / np.sqrt(s2sq), 0.0)
    return FaceStretch(det * cm.area[faces], energy, inv_smin)


class ChartSums(NamedTuple):
    """Per chart sums of FaceStretch; with ``area`` (3D) they give L2 and L-infinity."""

    area: np.ndarray
    uv_area: np.ndarray
    energy: np.ndarray
    inv_smin: np.ndarray  # max over the chart's faces
    flips: np.ndarray  # faces whose UV area has the opposite sign of the chart's (or is 0)


def chart_sums(cm: ChartMesh, faces: np.ndarray, lab: np.ndarray, k: int, fs: FaceStretch) -> ChartSums:
    good = cm.good[faces]
    uv_area = np.bincount(lab, fs.uv_area, k)
    sign = np.where(uv_area < 0, -1.0, 1.0)
    flips = np.bincount(lab, good & (fs.uv_area * sign[lab] <= 0), k)
    inv_smin = np.zeros(k)
    np.maximum.at(inv_smin, lab, fs.inv_smin)
    area = np.bincount(lab, np.where(good, cm.area[faces], 0.0), k)
    return ChartSums(area, uv_area, np.bincount(lab, fs.energy, k), inv_smin, flips)


def l2_linf(s: ChartSums) -> tuple[np.ndarray, np.ndarray]:
    """Per-chart Sander L2 and L-infinity stretch with the chart scaled to its 3D area.

    Scaling UVs by c = sqrt(A3 / |A_uv|) multiplies every singular value by c.
    """
    c2 = s.area / np.maximum(np.abs(s.uv_area), 1e-300)
    c2 = np.where(s.area > 0, c2, 1.0)  # an empty chart (no area) measures 1: nothing to stretch
    l2 = np.sqrt(np.where(s.area > 0, s.energy / np.maximum(s.area, 1e-300), 1.0) / c2)
    return l2, s.inv_smin / np.sqrt(c2)
