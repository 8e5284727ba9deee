"""Straighten chart borders: hand over "ears", faces with two edges on a neighbouring chart.

A face f of chart A whose two edges border chart B has all three vertices in B already, so B
can take it at the UVs it gives those vertices: the border loses those two edges and gains f's
third one. A move is made when it shortens the border, the face lies unflipped in B within the
stretch bound, no vertex of it gets more than a full turn of UV angle in B, B's boundary does not
cross itself after it, and A does not lose its last face or get pinched at f's middle vertex. Moves of one pass share no vertex.
"""

from __future__ import annotations

import numpy as np

from texprep.geometry.atlas_flatten import FaceStretch, chart_sums, face_stretch, l2_linf
from texprep.geometry.atlas_mesh import (
    FULL_TURN,
    ChartMesh,
    boundary_segments,
    corner_angle,
    sorted_unique,
    uv_corner_angles,
)
from texprep.geometry.atlas_overlap import crossings


def smooth_borders(cm: ChartMesh, label: np.ndarray, cuv: np.ndarray, *, max_linf: float,
                   max_l2: float, passes: int = 4) -> tuple[np.ndarray, np.ndarray, FaceStretch]:
    """Labels and corner UVs after the ear moves, and every face's stretch terms at those UVs."""
    label, cuv = label.copy(), cuv.copy()
    corners = cm.corners
    # each face's stretch terms, kept with its UVs (a face's terms depend on its UVs alone)
    fs = FaceStretch(*(np.array(a) for a in face_stretch(cm, np.arange(cm.nf), cuv)))
    for _ in range(passes):
        moved = _one_pass(cm, label, cuv, max_linf, max_l2, corners, fs)
        if not moved:
            break
    return label, cuv, fs


def _one_pass(cm, label, cuv, max_linf, max_l2, corners, fs_all: FaceStretch) -> int:
    nf = cm.nf
    tw = cm.twin
    other = np.append(label, -1)[cm.twin_face].reshape(nf, 3)  # the chart across each edge, -1 none
    own = label[:, None]
    # the ear: edges e and e+1 (around corner e+1) border the same other chart, edge e+2 does not
    cand = []
    for e in range(3):
        e1, e2 = (e + 1) % 3, (e + 2) % 3
        ok = (other[:, e] >= 0) & (other[:, e] == other[:, e1]) & (other[:, e] != own[:, 0])
        ok &= other[:, e2] != other[:, e]
        ok &= label >= 0
        f = np.flatnonzero(ok)
        cand.append(np.stack([f, np.full(len(f), e)], 1))
    cand = np.concatenate(cand)
    if not len(cand):
        return 0
    f, e = cand[:, 0], cand[:, 1]
    e1, e2 = (e + 1) % 3, (e + 2) % 3
    a_chart, b_chart = label[f], other[f, e]
    size = np.bincount(label[label >= 0], minlength=int(label.max()) + 1)
    third = other[f, e2]
    keeps_a = (third == a_chart) | (size[a_chart] == 1)
    # shorter border: lose edges e and e+1, gain e+2 (unless it borders B's twin or nothing)
    hl = cm.half_edge_len
    gain = np.where(third >= 0, hl[3 * f + e2], 0.0)
    shorter = hl[3 * f + e] + hl[3 * f + e1] > gain * (1 + 1e-9)
    f, e, e1, e2, a_chart, b_chart = (x[keeps_a & shorter] for x in (f, e, e1, e2, a_chart, b_chart))
    if not len(f):
        return 0
    # B's UVs for the face's corners: edge e runs corner e -> e1; its twin runs e1 -> e
    t0, t1 = tw[3 * f + e], tw[3 * f + e1]
    flat = cuv.reshape(-1, 2)
    new = np.empty((len(f), 3, 2))
    rows = np.arange(len(f))
    new[rows, e] = flat[_next(t0)]
    new[rows, e1] = flat[t0]
    new[rows, e2] = flat[t1]  # t1 runs e2 -> e1
    fs = face_stretch(cm, f, new)
    area = cm.area[f]
    good = (fs.uv_area > 0) & (fs.inv_smin <= max_linf) & (fs.energy <= max_l2 ** 2 * area)
    # UV angle around each of its vertices in B must stay within a full turn
    angles = uv_corner_angles(new)
    turn, _ = _chart_vertex(cm, corners, label, cuv, np.repeat(b_chart, 3), cm.tri[f].ravel())
    good &= np.all(turn.reshape(-1, 3) + angles <= FULL_TURN, axis=1)
    # A keeps its middle vertex's other faces connected: f must be A's only face there
    _, count = _chart_vertex(cm, corners, label, cuv, a_chart, cm.tri[f, e1])
    good &= count == 1
    f, new, a_chart, b_chart = f[good], new[good], a_chart[good], b_chart[good]
    fs = FaceStretch(*(a[good] for a in fs))
    # one pass moves faces that share no vertex (deterministic order: face id)
    used = np.zeros(len(cm.P), dtype=bool)
    pick = []
    for i in np.argsort(f, kind="stable").tolist():
        v = cm.tri[f[i]]
        if used[v].any():
            continue
        used[v] = True
        pick.append(i)
    pick = np.array(pick, dtype=np.int64)
    if not len(pick):
        return 0
    old_label, old_uv = label[f[pick]].copy(), cuv[f[pick]].copy()
    old_fs = [a[f[pick]].copy() for a in fs_all]
    label[f[pick]] = b_chart[pick]
    cuv[f[pick]] = new[pick]
    for arr, val in zip(fs_all, fs, strict=True):
        arr[f[pick]] = val[pick]
    # both charts of a move must stay within the bounds (A can get worse by losing a good face)
    for _ in range(4):
        bad = _over_bounds(cm, label, fs_all, max_l2, max_linf, np.r_[a_chart[pick], b_chart[pick]])
        bad |= _self_crossing(cm, label, cuv, sorted_unique(b_chart[pick]), len(bad))
        undo = bad[a_chart[pick]] | bad[b_chart[pick]]
        undo &= label[f[pick]] == b_chart[pick]  # not undone yet
        if not undo.any():
            break
        label[f[pick[undo]]] = old_label[undo]
        cuv[f[pick[undo]]] = old_uv[undo]
        for arr, val in zip(fs_all, old_fs, strict=True):
            arr[f[pick[undo]]] = val[undo]
    return int(np.sum(label[f[pick]] == b_chart[pick]))


def _self_crossing(cm, label, cuv, charts: np.ndarray, k: int) -> np.ndarray:
    """Charts (of ``charts``) whose boundary now crosses itself: a taken ear reached over."""
    mine = np.zeros(k + 1, dtype=bool)
    mine[charts] = True
    faces = np.flatnonzero(mine[np.where(label >= 0, label, k)])
    h, a, b, va, vb = boundary_segments(cm, label, faces, cuv)
    return crossings(label[h // 3], np.arange(len(h)), a, b, va, vb, k) > 0


def _over_bounds(cm, label, fs: FaceStretch, max_l2, max_linf, charts: np.ndarray) -> np.ndarray:
    """Per chart id: True where one of ``charts`` now breaks a bound or has a flip."""
    k = int(label.max()) + 1
    mine = np.zeros(k + 1, dtype=bool)
    mine[charts] = True
    faces = np.flatnonzero(mine[np.where(label >= 0, label, k)])
    sums = chart_sums(cm, faces, label[faces], k, FaceStretch(*(a[faces] for a in fs)))
    l2, linf = l2_linf(sums)
    return ((l2 > max_l2) | (linf > max_linf) | (sums.flips > 0)) & mine[:k]


def _chart_vertex(cm, corners, label, cuv, chart: np.ndarray, vert: np.ndarray):
    """UV angle summed over ``chart``'s corners at ``vert`` (pairwise), and how many they are."""
    row, corner = corners.expand(vert)
    mine = label[corner // 3] == chart[row]
    row, corner = row[mine], corner[mine]
    angle = corner_angle(cuv, corner)
    return np.bincount(row, angle, len(vert)), np.bincount(row, minlength=len(vert))


def _next(h: np.ndarray) -> np.ndarray:
    return h - h % 3 + (h % 3 + 1) % 3
