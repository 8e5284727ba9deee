"""Mesh loading: texprep's own OBJ, OFF, glTF and binary PLY readers, trimesh for STL and other
PLY, pymeshlab (in a child process, with a timeout) for what trimesh cannot read.
Rules: docs/loading.md."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texprep.errors import InputError, TexprepError, kind_of
from texprep.geometry.normals import smooth_normals
from texprep.geometry.validate import check_file_size, check_geometry, check_indices
from texprep.types import Mesh

SUPPORTED = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")
# formats pymeshlab can take over when trimesh fails or finds no faces (e.g. PLY tristrips)
MESHLAB_FALLBACK = {".ply", ".stl"}


@dataclass
class _Part:
    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uvs: np.ndarray | None


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    ok = np.isfinite(length) & (length > 1e-300)
    return np.where(ok, v / np.where(ok, length, 1.0), fallback)


def _cofactor(m3: np.ndarray) -> np.ndarray:
    """det(M) * inv(M).T, defined (and finite) for singular M too, e.g. a zero-scale node."""
    return np.stack([np.cross(m3[1], m3[2]), np.cross(m3[2], m3[0]), np.cross(m3[0], m3[1])])


def _from_trimesh(
    geom, transform: np.ndarray | None, path: Path, weld: bool = False
) -> _Part | None:
    import trimesh

    if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
        return None
    # the file's normals live only in the cache; asking for vertex_normals would compute them
    vn = geom._cache.cache.get("vertex_normals")
    pos = np.asarray(geom.vertices, np.float64)
    faces = np.asarray(geom.faces, np.int64)
    check_indices(faces, len(pos), path)
    uv = getattr(geom.visual, "uv", None)
    uv = None if uv is None or len(uv) != len(pos) else np.asarray(uv, np.float64)
    vn = None if vn is None or len(vn) != len(pos) else np.asarray(vn, np.float64)
    if weld and uv is None and vn is None:
        # STL stores every triangle with its own corners: weld exactly equal positions so the
        # mesh is connected (smooth normals, real seams) instead of a triangle soup
        pos, inverse = np.unique(pos, axis=0, return_inverse=True)
        faces = inverse.reshape(-1)[faces]
    return _placed(_Part(pos, faces, vn, uv), transform)


def _placed(part: _Part, transform: np.ndarray | None) -> _Part:
    """``part`` moved by a node's 4x4 ``transform`` (normals and winding follow it)."""
    if transform is None or np.allclose(transform, np.eye(4)):
        return part
    m3 = transform[:3, :3]
    pos = part.positions @ m3.T + transform[:3, 3]
    det = np.linalg.det(m3)
    vn, faces = part.normals, part.faces
    if vn is not None:
        # normals transform by the inverse transpose; its direction is the cofactor
        # matrix's (times sign(det)), which also exists for a singular (zero-scale) node
        vn = vn @ (_cofactor(m3) * (-1.0 if det < 0 else 1.0)).T
    if det < 0:
        faces = faces[:, [0, 2, 1]]  # a mirroring transform flips the winding back
    return _Part(pos, faces, vn, part.uvs)


def _read_bounded(path: Path, size: int) -> bytes:
    """The file's bytes, refused if it grew past the ``size`` its size check saw."""
    with open(path, "rb") as fh:
        data = fh.read(size + 1)
    if len(data) != size:
        raise InputError("file changed size while it was read", path)
    return data


def _read_obj(path: Path, size: int) -> list[_Part]:
    from texprep.geometry.obj import read_obj

    obj = read_obj(path, size=size)  # read in chunks: the whole text is never held
    return [_Part(obj.positions, obj.faces, obj.normals, obj.uvs)]


def _read_off(path: Path, size: int) -> list[_Part]:
    from texprep.geometry.off import read_off

    positions, faces = read_off(path, _read_bounded(path, size))
    return [_Part(positions, faces, None, None)]


def _read_ply(path: Path, size: int) -> list[_Part] | None:
    """Binary PLY of a common layout (texprep/geometry/ply.py); None: trimesh reads it."""
    from texprep.geometry.ply import read_ply

    ply = read_ply(path, _read_bounded(path, size))
    if ply is None:
        return None
    check_indices(ply.faces, len(ply.positions), path)
    return [_Part(ply.positions, ply.faces, ply.normals, ply.uvs)] if len(ply.faces) else []


def _read_gltf(path: Path, max_bytes: int | None) -> list[_Part]:
    from texprep.gltf.read import read_primitives

    return [
        _placed(_Part(p.positions, p.faces, p.normals, p.uvs), p.transform)
        for p in read_primitives(path, max_bytes)
        if len(p.faces)
    ]


def _check_stl(path: Path) -> None:
    """A binary STL's triangle count must match its size (trimesh would try it as text)."""
    with open(path, "rb") as fh:
        head = fh.read(84)
        size = fh.seek(0, 2)
    if len(head) < 84:
        if head.lstrip().startswith(b"solid"):
            return
        raise InputError(f"not an STL file ({size} bytes, a binary STL needs at least 84)", path)
    count = int.from_bytes(head[80:84], "little")
    if size == 84 + 50 * count:
        return
    with open(path, "rb") as fh:
        sample = fh.read(1 << 16)
    if sample.lstrip().startswith(b"solid") and b"\x00" not in sample:
        return  # ASCII STL
    raise InputError(
        f"binary STL header says {count:,} triangles ({84 + 50 * count:,} bytes) "
        f"but the file has {size:,} bytes",
        path,
    )


def _read_trimesh(path: Path) -> list[_Part]:
    import trimesh

    # process=False: merging vertices would weld the UV seams trimesh split on load
    loaded = trimesh.load(str(path), process=False)
    weld = path.suffix.lower() == ".stl"
    if isinstance(loaded, trimesh.Scene):
        parts = []
        for node in loaded.graph.nodes_geometry:
            transform, name = loaded.graph[node]
            part = _from_trimesh(
                loaded.geometry[name], np.asarray(transform, np.float64), path, weld
            )
            if part is not None:
                parts.append(part)
        return parts
    part = _from_trimesh(loaded, None, path, weld)
    return [] if part is None else [part]


def _meshlab_arrays(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """(positions, faces, vertex count, uvs) as pymeshlab reads them (runs in a child process)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(path)
    m = ms.current_mesh()
    faces = np.asarray(m.face_matrix(), np.int64)
    uv = np.asarray(m.vertex_tex_coord_matrix(), np.float64) if m.has_vertex_tex_coord() else None
    return np.asarray(m.vertex_matrix(), np.float64), faces, m.vertex_number(), uv


def _read_meshlab(path: Path) -> list[_Part]:
    from texprep.isolate import run_isolated

    # a child process: on some broken files (an OFF face index out of range) pymeshlab loads
    # garbage and corrupts its heap, which aborts the interpreter it runs in; the default
    # child timeout bounds a file it would read forever
    positions, faces, n, uv = run_isolated(
        _meshlab_arrays, str(path), label=f"pymeshlab reading '{path.name}'"
    )
    if len(faces) == 0:
        return []
    check_indices(faces, n, path)
    # pymeshlab computes (unnormalised) normals itself, so file normals cannot be told apart
    return [_Part(positions, faces, None, uv)]


def _sealed(a: np.ndarray | None) -> np.ndarray | None:
    """``a`` made read-only when this loader owns all of it, so Mesh shares it, not copies it."""
    if a is not None and a.base is None and a.flags.c_contiguous:
        a.setflags(write=False)
    return a


def _merge(parts: list[_Part], path: Path) -> Mesh:
    if len(parts) == 1:  # the usual case: no concatenated copies of a big mesh
        positions, faces = parts[0].positions, parts[0].faces
    else:
        offsets = np.cumsum([0] + [len(p.positions) for p in parts])
        positions = np.concatenate([p.positions for p in parts])
        faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets[:-1], strict=True)])
    check_geometry(positions, faces, path)
    normals = []
    for p in parts:
        if p.normals is None:
            normals.append(smooth_normals(p.positions, p.faces))
            continue
        length = np.linalg.norm(p.normals, axis=1, keepdims=True)
        ok = np.isfinite(length) & (length > 1e-300)
        if ok.all():  # the usual case: no smooth normals to compute (a tenth of a big load)
            normals.append(p.normals / length)
        else:
            normals.append(_unit(p.normals, smooth_normals(p.positions, p.faces)))
    # UVs survive only if every part has them: a partial set would be meaningless zeros
    uvs = None
    if all(p.uvs is not None for p in parts):
        uvs = parts[0].uvs if len(parts) == 1 else np.concatenate([p.uvs for p in parts])
        if not np.isfinite(uvs).all():
            raise InputError("texture coordinates contain NaN or infinite values", path)
    vn = normals[0] if len(normals) == 1 else np.concatenate(normals)
    return Mesh(*(_sealed(a) for a in (positions, faces, vn, uvs)), name=path.stem)


def load_mesh(path: str | Path, *, max_bytes: int | None = None) -> Mesh:
    """Load one triangle mesh (a scene's meshes merged with their transforms applied).

    Keeps the file's vertex normals and UVs (bottom-left origin) where it has them, computes
    area-weighted smooth normals otherwise. Raises InputError for a missing, unknown, too large
    (over ``max_bytes``, default validate.max_mesh_bytes()), unparsable, empty, out-of-range or
    non-finite mesh. OBJ and glTF go through texprep's own strict readers (docs/loading.md).
    """
    p = Path(path)
    if not p.exists() and not os.path.lexists(p):
        raise InputError("file not found", p)
    if not p.is_file():
        raise InputError(f"not a file: it is {kind_of(p)}", p)
    ext = p.suffix.lower()
    if ext not in SUPPORTED:
        raise InputError(
            f"unsupported mesh format '{ext or p.name}' (supported: {', '.join(SUPPORTED)})", p
        )
    size = check_file_size(p, max_bytes)  # before any reader touches the content
    try:
        if ext == ".obj":
            parts = _read_obj(p, size)
        elif ext == ".off":
            parts = _read_off(p, size)
        elif ext in (".gltf", ".glb"):
            parts = _read_gltf(p, max_bytes)
        elif ext == ".ply" and (ply := _read_ply(p, size)) is not None:
            parts = ply
        else:
            if ext == ".stl":
                _check_stl(p)
            parts = _read_other(p, ext)
    except OSError as exc:  # vanished, unreadable, an I/O error: the user's file, exit 2
        raise InputError(f"cannot read mesh: {exc.strerror or exc}", p) from exc
    except MemoryError:
        raise InputError("not enough memory to load this mesh", p) from None
    if not parts:
        raise InputError("mesh is empty (no faces)", p)
    return _merge(parts, p)


def _read_other(p: Path, ext: str) -> list[_Part]:
    """PLY / STL: trimesh, then pymeshlab for what trimesh cannot read."""
    error = None
    try:
        parts = _read_trimesh(p)
    except InputError as exc:  # readable, but unusable (e.g. face indices out of range)
        parts, error = [], exc
    except OSError:  # cannot read the file at all: pymeshlab could not either
        raise
    except Exception as exc:  # trimesh raises many types for broken files
        parts, error = [], exc
    # an InputError means trimesh read the file and its content is unusable: pymeshlab would
    # only read the same bad data (on bad face indices it corrupts its heap and aborts)
    if not parts and ext in MESHLAB_FALLBACK and not isinstance(error, InputError):
        try:
            parts = _read_meshlab(p)
        except InputError:
            raise
        except Exception as exc:  # pymeshlab raises its own exception type
            error = error or exc
    if not parts:
        if isinstance(error, InputError):
            raise error
        if error is not None:
            # a TexprepError from the pymeshlab child already names the reader and the error
            detail = (
                error.message
                if isinstance(error, TexprepError)
                else f"{type(error).__name__}: {error}"
            )
            raise InputError(f"cannot parse mesh: {detail}", p) from error
    return parts
