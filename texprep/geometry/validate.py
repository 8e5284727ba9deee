"""Mesh checks: hard errors for unusable input, and a report of the survivable oddities."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.types import Mesh

# a face is zero-area below this fraction of the squared bounding-box diagonal
ZERO_AREA_REL = 1e-12
# beyond this |coordinate| squared lengths and areas overflow float64 (1e150**2 * 3 < 1.8e308)
MAX_COORDINATE = 1e150
# mesh files larger than this are refused before any reading; TEXPREP_MAX_MESH_BYTES overrides
DEFAULT_MAX_MESH_BYTES = 1 << 30
MAX_MESH_BYTES_ENV = "TEXPREP_MAX_MESH_BYTES"


def max_mesh_bytes() -> int:
    """The largest mesh file (bytes) texprep reads: $TEXPREP_MAX_MESH_BYTES or 1 GiB."""
    raw = os.environ.get(MAX_MESH_BYTES_ENV, "").strip()
    if not raw:
        return DEFAULT_MAX_MESH_BYTES
    try:
        value = int(float(raw))
    except (ValueError, OverflowError):  # "lots", "nan", "inf"
        value = 0
    if value <= 0:
        raise InputError(f"{MAX_MESH_BYTES_ENV}={raw!r} is not a positive number of bytes")
    return value


def check_file_size(path: str | Path, limit: int | None = None) -> int:
    """The size of ``path`` in bytes; InputError if it is over ``limit`` (max_mesh_bytes())."""
    limit = max_mesh_bytes() if limit is None else limit
    try:
        size = Path(path).stat().st_size
    except OSError as exc:
        raise InputError(f"cannot read file: {exc.strerror}", path) from exc
    if size > limit:
        raise InputError(
            f"file is {size:,} bytes, over the {limit:,}-byte limit for meshes "
            f"(set {MAX_MESH_BYTES_ENV} to raise it)",
            path,
        )
    return size


def check_geometry(positions: np.ndarray, faces: np.ndarray, path: str | Path) -> None:
    """Raise InputError if the mesh has no faces or non-finite coordinates."""
    if len(faces) == 0 or len(positions) == 0:
        raise InputError("mesh is empty (no faces)", path)
    check_indices(faces, len(positions), path)
    lo, hi = float(np.min(positions)), float(np.max(positions))  # NaN propagates: no pass per row
    if np.isfinite(lo) and np.isfinite(hi) and max(-lo, hi) <= MAX_COORDINATE:
        return  # the usual case; else the per-row checks below find what and how many
    bad = ~np.isfinite(positions).all(axis=1)
    if bad.any():
        raise InputError(f"{int(bad.sum())} vertices have NaN or infinite coordinates", path)
    big = np.abs(positions).max(axis=1) > MAX_COORDINATE
    if big.any():
        worst = float(np.abs(positions).max())
        raise InputError(
            f"{int(big.sum())} vertices have coordinates beyond ±{MAX_COORDINATE:g} "
            f"(largest {worst:g}): lengths and areas would overflow",
            path,
        )


def check_unwrappable(mesh: Mesh, path: str | Path | None = None) -> None:
    """Raise InputError if every face is degenerate (the rule every unwrap method applies).

    Degenerate = a repeated corner index, or an area at most ZERO_AREA_REL times the squared
    bounding-box diagonal (the same count as mesh_report's ``degenerate_faces``).
    """
    where = path if path is not None else mesh.name
    if mesh.n_faces == 0:
        raise InputError("mesh has no faces: nothing to unwrap", where)
    if not _any_usable(mesh.positions, mesh.indices):
        raise InputError(
            f"all {mesh.n_faces} faces are degenerate (zero area): nothing to unwrap", where
        )


# _any_usable looks at this many faces first, then 8 times more each round
FIRST_CHUNK = 1024


def _any_usable(pos: np.ndarray, idx: np.ndarray) -> bool:
    """``not _degenerate(pos, idx).all()``, in growing chunks: a real mesh stops at its first."""
    diag2 = _diag2(pos)
    lo, size = 0, FIRST_CHUNK
    while lo < len(idx):
        if not _degenerate(pos, idx[lo : lo + size], diag2).all():
            return True
        lo, size = lo + size, size * 8
    return False


def _diag2(pos: np.ndarray) -> float:
    """Squared bounding-box diagonal: np.ptp(pos, axis=0), on contiguous columns (faster)."""
    if not len(pos):
        return 0.0
    cols = np.ascontiguousarray(np.asarray(pos).T)
    return float(np.sum((cols.max(axis=1) - cols.min(axis=1)) ** 2))


def _degenerate(pos: np.ndarray, idx: np.ndarray, diag2: float | None = None) -> np.ndarray:
    """Per face: a repeated index, or zero area relative to the bounding box (of all ``pos``)."""
    diag2 = _diag2(pos) if diag2 is None else diag2
    area = face_areas(pos, idx)
    repeated = (idx[:, 0] == idx[:, 1]) | (idx[:, 1] == idx[:, 2]) | (idx[:, 2] == idx[:, 0])
    return repeated | (area <= ZERO_AREA_REL * diag2)


def check_indices(faces: np.ndarray, n_vertices: int, path: str | Path) -> None:
    """Raise InputError if a face refers to a vertex index outside [0, n_vertices)."""
    if not len(faces):
        return
    if faces.min() >= 0 and faces.max() < n_vertices:
        return  # the usual case, in two reductions; else the per-row check counts the faces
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
    return corner_cross(*(pos_t[:, i] for i in idx_t))


def corner_cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(b - a) x (c - a) of (3, F) corner positions, as face_cross_t computes it."""
    e1 = b - a
    e2 = c - a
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
    diag2 = _diag2(pos)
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
