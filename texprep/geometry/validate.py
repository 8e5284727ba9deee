"""Mesh checks: hard errors for unusable input, and a report of the survivable oddities."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.types import Mesh

# a face is zero-area below this fraction of the squared bounding-box diagonal
ZERO_AREA_REL = 1e-12


def check_geometry(positions: np.ndarray, faces: np.ndarray, path: str | Path) -> None:
    """Raise InputError if the mesh has no faces or non-finite coordinates."""
    if len(faces) == 0 or len(positions) == 0:
        raise InputError("mesh is empty (no faces)", path)
    check_indices(faces, len(positions), path)
    bad = ~np.isfinite(positions).all(axis=1)
    if bad.any():
        raise InputError(f"{int(bad.sum())} vertices have NaN or infinite coordinates", path)


def check_indices(faces: np.ndarray, n_vertices: int, path: str | Path) -> None:
    """Raise InputError if a face refers to a vertex index outside [0, n_vertices)."""
    if not len(faces):
        return
    bad = ((faces < 0) | (faces >= n_vertices)).any(axis=1)
    if bad.any():
        raise InputError(
            f"{int(bad.sum())} faces refer to vertices that do not exist "
            f"(the mesh has {n_vertices} vertices)",
            path,
        )


def face_cross(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Per-face (b - a) x (c - a): direction is the normal, length twice the area."""
    return face_cross_t(np.ascontiguousarray(positions.T), np.ascontiguousarray(indices.T)).T


def face_cross_t(pos_t: np.ndarray, idx_t: np.ndarray) -> np.ndarray:
    """face_cross on transposed (3, N) positions and (3, F) indices, giving (3, F): faster."""
    a = pos_t[:, idx_t[0]]
    e1 = pos_t[:, idx_t[1]] - a
    e2 = pos_t[:, idx_t[2]] - a
    return np.stack(
        [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ]
    )


def face_areas(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(face_cross(positions, indices), axis=1)


def _edge_counts(faces: np.ndarray) -> np.ndarray:
    """How many faces use each undirected edge (edges with equal ends are skipped)."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    e = e[e[:, 0] != e[:, 1]]
    if not len(e):
        return np.zeros(0, np.int64)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return counts


def _components(faces: np.ndarray, n: int) -> int:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    used = np.zeros(n, bool)
    used[faces.ravel()] = True
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    return int(len(np.unique(labels[used])))


def mesh_report(mesh: Mesh) -> dict:
    """Count what a loaded mesh may legally contain but later stages should know about.

    Topology (edges, components) is counted on vertices welded by exact position, so the UV
    and normal seams a loader split do not show up as boundaries.
    """
    pos, idx = mesh.positions, mesh.indices
    diag2 = float(np.sum(np.ptp(pos, axis=0) ** 2)) if len(pos) else 0.0
    area = face_areas(pos, idx)
    repeated = (idx[:, 0] == idx[:, 1]) | (idx[:, 1] == idx[:, 2]) | (idx[:, 2] == idx[:, 0])
    zero = area <= ZERO_AREA_REL * diag2
    referenced = np.zeros(len(pos), bool)
    referenced[idx.ravel()] = True

    _, weld = np.unique(pos, axis=0, return_inverse=True)
    wf = weld.reshape(-1)[idx]
    counts = _edge_counts(wf)
    boundary = int((counts == 1).sum())
    return {
        "n_vertices": int(len(pos)),
        "n_faces": int(len(idx)),
        "degenerate_faces": int((repeated | zero).sum()),
        "zero_area_faces": int(zero.sum()),
        "repeated_index_faces": int(repeated.sum()),
        "unreferenced_vertices": int((~referenced).sum()),
        "boundary_edges": boundary,
        "non_manifold_edges": int((counts > 2).sum()),
        "connected_components": _components(wf, int(weld.max()) + 1) if len(idx) else 0,
        "closed": bool(len(idx)) and boundary == 0,
        "surface_area": float(area.sum()),
    }
