"""Initial charts: small, nearly flat regions grown from seeds over the dual graph.

Seeds sit one per voxel of a grid sized for ``faces_per_seed`` faces; every face joins its
nearest seed by a multi-source Dijkstra whose edge cost is the centroid distance times a
penalty for the bend between the two faces, so regions stop at creases. A region whose faces
leave its mean normal by more than ``max_angle``, or whose LSCM flattening fails the stretch
bounds, gets a new seed at its worst face, and only the regions that changed are flattened
again.
"""

from __future__ import annotations

import math

import numpy as np

from texprep.geometry.atlas_flatten import area_normals, chart_sums, face_stretch, l2_linf, lscm
from texprep.geometry.atlas_mesh import (
    FULL_TURN,
    ChartMesh,
    boundary_segments,
    group_extreme,
    uv_corner_angles,
)
from texprep.geometry.atlas_overlap import crossings

BEND_PENALTY = 8.0  # cost of crossing an edge grows with 1 - cos(dihedral) times this


def _graph(cm: ChartMesh):
    import scipy.sparse as sp

    bend = 1.0 - np.einsum("ij,ij->i", cm.normal[cm.f1], cm.normal[cm.f2])
    w = np.linalg.norm(cm.centroid[cm.f1] - cm.centroid[cm.f2], axis=1) * (1.0 + BEND_PENALTY * bend)
    w = np.maximum(w, 1e-300)  # scipy drops explicit zeros, which would cut the graph
    rows, cols = np.r_[cm.f1, cm.f2], np.r_[cm.f2, cm.f1]
    return sp.csr_matrix((np.r_[w, w], (rows, cols)), shape=(cm.nf, cm.nf))


def _grid_seeds(cm: ChartMesh, faces_per_seed: float) -> np.ndarray:
    """One seed per occupied voxel: the good face whose centroid is nearest the voxel centre."""
    good = np.flatnonzero(cm.good)
    mean_area = float(cm.area[good].mean())
    cell = math.sqrt(mean_area * faces_per_seed)
    q = cm.centroid[good] / cell
    cellid = np.floor(q)
    dist = np.linalg.norm(q - cellid - 0.5, axis=1)
    ci = (cellid - cellid.min(0)).astype(np.int64)
    span = ci.max(0) + 1
    key = (ci[:, 0] * span[1] + ci[:, 1]) * span[2] + ci[:, 2]
    order = np.lexsort((dist, key))
    first = np.r_[True, key[order][1:] != key[order][:-1]]
    return np.sort(good[order[first]])


def _partition(graph, seeds: np.ndarray, nf: int) -> np.ndarray:
    """Seed face id of every face (-1 where no seed reaches)."""
    from scipy.sparse.csgraph import dijkstra

    # the graph is symmetric: a directed search sees each edge once (an undirected one also walks
    # the transpose, which it builds per call) and reaches the same distances and sources
    _, _, src = dijkstra(graph, directed=True, indices=seeds, min_only=True, return_predecessors=True)
    return src.astype(np.int64)


def initial_charts(
    cm: ChartMesh,
    *,
    faces_per_seed: float,
    max_angle: float,
    max_l2: float,
    max_linf: float,
    max_rounds: int = 12,
) -> tuple[np.ndarray, np.ndarray]:
    """Chart id per face (0..k-1, good faces only; -1 for unusable faces) and corner UVs."""
    graph = _graph(cm)
    good = cm.good
    seeds = _grid_seeds(cm, faces_per_seed)
    cos_max = math.cos(math.radians(max_angle))
    src = np.full(cm.nf, -1, dtype=np.int64)
    cuv = np.zeros((cm.nf, 3, 2))
    solved = np.zeros(cm.nf, dtype=bool)  # face's chart unchanged since it was flattened
    flagged = np.zeros(cm.nf, dtype=bool)  # face's chart failed its last check
    for _ in range(max_rounds):
        new = _partition(graph, seeds, cm.nf)
        lost = good & (new < 0)
        if lost.any():  # a part no seed reaches (its own component): seed it and go again
            seeds = np.union1d(seeds, _component_seeds(graph, lost))
            continue
        new[~good] = -1
        moved = good & (src != new)
        changed_seed = np.zeros(cm.nf + 1, dtype=bool)  # by seed face id; index -1: the last
        changed_seed[src[moved]] = changed_seed[new[moved]] = True
        dirty = changed_seed[new] | ~solved
        dirty &= good
        src = new
        if not dirty.any():
            break
        faces = np.flatnonzero(dirty)
        cuv[faces] = lscm(cm, faces, src)
        solved[faces] = True
        extra, bad = _bad_chart_seeds(cm, src, cuv, faces, cos_max, max_l2, max_linf)  # changed only
        flagged[faces] = False
        flagged[bad] = True
        if not len(extra):
            break
        seeds = np.union1d(seeds, extra)
    still = np.flatnonzero(flagged & (src >= 0))
    if len(still):  # what seeding could not fix becomes one chart per face: merging regrows it
        src[still] = still
        cuv[still] = _face_layout(cm, still)
    ids, label = np.unique(src, return_inverse=True)
    label = label.astype(np.int64)
    if len(ids) and ids[0] == -1:
        label -= 1  # unusable faces: -1
    return label, cuv


def _component_seeds(graph, lost: np.ndarray) -> np.ndarray:
    """One seed (the lowest face) per connected part of the unreached good faces."""
    from scipy.sparse.csgraph import connected_components

    faces = np.flatnonzero(lost)
    sub = graph[faces][:, faces]
    _, comp = connected_components(sub, directed=False)
    order = np.lexsort((faces, comp))
    first = np.r_[True, comp[order][1:] != comp[order][:-1]]
    return faces[order[first]]


def _bad_chart_seeds(cm, src, cuv, faces, cos_max, max_l2, max_linf):
    """A new seed at the worst face of every chart of ``faces`` (whole charts) that bends too
    far or flattens badly, and the faces of every bad chart (fixable by a seed or not)."""
    rank = np.zeros(cm.nf + 1, dtype=np.int64)  # chart index of each seed, in seed order (no sort)
    rank[src[faces]] = 1
    k = int(rank.sum())
    lab = (np.cumsum(rank) - 1)[src[faces]]
    n = area_normals(cm, faces, lab, k)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    align = np.einsum("ij,ij->i", cm.normal[faces], n[lab])
    align[faces == src[faces]] = np.inf  # never pick a seed again
    fs = face_stretch(cm, faces, cuv[faces])
    sums = chart_sums(cm, faces, lab, k, fs)
    l2, linf = l2_linf(sums)
    bad = (sums.flips > 0) | (l2 > max_l2) | (linf > max_linf)
    chart = np.full(cm.nf, -1, dtype=np.int64)
    chart[faces] = lab
    h, a, b, va, vb = boundary_segments(cm, chart, faces, cuv)
    bad |= crossings(chart[h // 3], np.arange(len(h)), a, b, va, vb, k) > 0  # self-overlap
    key = lab[:, None].astype(np.int64) * len(cm.P) + cm.tri[faces]
    vid, inv = np.unique(key.ravel(), return_inverse=True)
    turn = np.bincount(inv, uv_corner_angles(cuv[faces]).ravel(), len(vid))
    bad[vid[turn > FULL_TURN] // len(cm.P)] = True  # wedges folded over a vertex
    n_faces = np.bincount(lab, minlength=k)
    euler = np.bincount(vid // len(cm.P), minlength=k) - (3 * n_faces + np.bincount(chart[h // 3], minlength=k)) // 2 + n_faces
    bad |= euler != 1  # a ring (or worse) cannot lie flat without overlap: split it
    # where it folds over a vertex, seed a face at that vertex (the fold is local)
    at_fold = (turn > FULL_TURN)[inv].reshape(-1, 3).any(axis=1)  # a corner at a folded vertex
    align[at_fold] -= 4.0  # ranks them worst
    worst = group_extreme(align, lab, k)  # each chart's worst-aligned face
    bad |= align[worst] < cos_max
    bad &= n_faces > 1  # a single face is as flat as it gets
    bad_faces = faces[bad[lab]]
    bad &= np.isfinite(align[worst])
    return faces[worst[bad]], bad_faces


def _face_layout(cm: ChartMesh, faces: np.ndarray) -> np.ndarray:
    """Each face flat in its own frame: corners (0, 0), (|e1|, 0), (e2.x, e2.y)."""
    P, tri = cm.P, cm.tri[faces]
    e1, e2 = P[tri[:, 1]] - P[tri[:, 0]], P[tri[:, 2]] - P[tri[:, 0]]
    l1 = np.linalg.norm(e1, axis=1)
    x = e1 / np.maximum(l1, 1e-300)[:, None]
    y = np.cross(cm.normal[faces], x)
    out = np.zeros((len(faces), 3, 2))
    out[:, 1, 0] = l1
    out[:, 2, 0] = np.einsum("ij,ij->i", e2, x)
    out[:, 2, 1] = np.einsum("ij,ij->i", e2, y)
    return out
