"""Mesh loading: trimesh for the usual formats, pymeshlab for what trimesh cannot read."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.geometry.validate import check_geometry, face_cross
from texprep.types import Mesh

SUPPORTED = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")
# formats pymeshlab can take over when trimesh fails or finds no faces (e.g. PLY tristrips)
MESHLAB_FALLBACK = {".obj", ".ply", ".stl", ".off"}


@dataclass
class _Part:
    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uvs: np.ndarray | None


def smooth_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (sum of face cross products); +Z where none is defined."""
    cross = face_cross(positions, faces)
    n = len(positions)
    acc = np.stack(
        [np.bincount(faces.ravel(), np.repeat(cross[:, k], 3), minlength=n) for k in range(3)],
        axis=1,
    )
    return _unit(acc, np.array([0.0, 0.0, 1.0]))


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    ok = np.isfinite(length) & (length > 1e-300)
    return np.where(ok, v / np.where(ok, length, 1.0), fallback)


def _from_trimesh(geom, transform: np.ndarray | None) -> _Part | None:
    import trimesh

    if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
        return None
    # the file's normals live only in the cache; asking for vertex_normals would compute them
    vn = geom._cache.cache.get("vertex_normals")
    pos = np.asarray(geom.vertices, np.float64)
    faces = np.asarray(geom.faces, np.int64)
    uv = getattr(geom.visual, "uv", None)
    uv = None if uv is None or len(uv) != len(pos) else np.asarray(uv, np.float64)
    vn = None if vn is None or len(vn) != len(pos) else np.asarray(vn, np.float64)
    if transform is not None and not np.allclose(transform, np.eye(4)):
        m3 = transform[:3, :3]
        pos = pos @ m3.T + transform[:3, 3]
        if vn is not None:
            vn = vn @ np.linalg.inv(m3)  # normals transform by the inverse transpose
        if np.linalg.det(m3) < 0:
            faces = faces[:, [0, 2, 1]]  # a mirroring transform flips the winding back
    return _Part(pos, faces, vn, uv)


def _read_trimesh(path: Path) -> list[_Part]:
    import trimesh

    # process=False: merging vertices would weld the UV seams trimesh split on load
    loaded = trimesh.load(str(path), process=False)
    if isinstance(loaded, trimesh.Scene):
        parts = []
        for node in loaded.graph.nodes_geometry:
            transform, name = loaded.graph[node]
            part = _from_trimesh(loaded.geometry[name], np.asarray(transform, np.float64))
            if part is not None:
                parts.append(part)
        return parts
    part = _from_trimesh(loaded, None)
    return [] if part is None else [part]


def _read_meshlab(path: Path) -> list[_Part]:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    m = ms.current_mesh()
    faces = np.asarray(m.face_matrix(), np.int64)
    if len(faces) == 0:
        return []
    uv = np.asarray(m.vertex_tex_coord_matrix(), np.float64) if m.has_vertex_tex_coord() else None
    # pymeshlab computes (unnormalised) normals itself, so file normals cannot be told apart
    return [_Part(np.asarray(m.vertex_matrix(), np.float64), faces, None, uv)]


def _merge(parts: list[_Part], path: Path) -> Mesh:
    offsets = np.cumsum([0] + [len(p.positions) for p in parts])
    positions = np.concatenate([p.positions for p in parts])
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets[:-1], strict=True)])
    check_geometry(positions, faces, path)
    normals = []
    for p in parts:
        smooth = smooth_normals(p.positions, p.faces)
        normals.append(smooth if p.normals is None else _unit(p.normals, smooth))
    # UVs survive only if every part has them: a partial set would be meaningless zeros
    uvs = None
    if all(p.uvs is not None for p in parts):
        uvs = np.concatenate([p.uvs for p in parts])
        if not np.isfinite(uvs).all():
            raise InputError("texture coordinates contain NaN or infinite values", path)
    return Mesh(positions, faces, np.concatenate(normals), uvs, name=path.stem)


def load_mesh(path: str | Path) -> Mesh:
    """Load one triangle mesh (a scene's meshes merged with their transforms applied).

    Keeps the file's vertex normals and UVs (bottom-left origin) where it has them, computes
    area-weighted smooth normals otherwise. Raises InputError for a missing, unknown,
    unparsable, empty or non-finite mesh.
    """
    p = Path(path)
    if not p.exists():
        raise InputError("file not found", p)
    if not p.is_file():
        raise InputError("not a file", p)
    ext = p.suffix.lower()
    if ext not in SUPPORTED:
        raise InputError(
            f"unsupported mesh format '{ext or p.name}' (supported: {', '.join(SUPPORTED)})", p
        )
    error = None
    try:
        parts = _read_trimesh(p)
    except Exception as exc:  # trimesh raises many types for broken files
        parts, error = [], exc
    if not parts and ext in MESHLAB_FALLBACK:
        try:
            parts = _read_meshlab(p)
        except Exception as exc:  # pymeshlab raises its own exception type
            error = error or exc
    if not parts:
        if error is not None:
            raise InputError(f"cannot parse mesh: {type(error).__name__}: {error}", p) from error
        raise InputError("mesh is empty (no faces)", p)
    return _merge(parts, p)
