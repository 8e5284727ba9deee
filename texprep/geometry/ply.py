"""A binary PLY reader for the common layouts: one numpy view per element, no per-face loop.

Reads ``binary_little_endian`` / ``binary_big_endian`` files whose elements before the last
one used are fixed-size (scalar properties only) and whose faces are either all polygons of one
size (``element face`` with one list property: a fixed-size record, so the whole element is a
single structured view) or ``tristrips`` (strips separated by -1, converted with alternating
winding, degenerate triangles dropped, as pymeshlab reads them). Positions are x, y, z;
normals nx, ny, nz; UVs s, t / u, v / texture_u, texture_v. Anything else (ASCII, polygons of
mixed size, list properties on vertices) returns None and the caller uses trimesh.
Indices are checked by the caller (0-based: N and any negative one are invalid).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texprep.errors import InputError

# PLY scalar type names (both spellings of the spec) -> numpy kind and size
_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}
_UV_NAMES = (("s", "t"), ("u", "v"), ("texture_u", "texture_v"), ("texture_s", "texture_t"))
MAX_HEADER = 1 << 16  # a real header is a few hundred bytes


@dataclass(frozen=True)
class PlyMesh:
    positions: np.ndarray  # (N, 3) float64
    faces: np.ndarray  # (T, 3) int64, unchecked
    normals: np.ndarray | None
    uvs: np.ndarray | None


@dataclass
class _Element:
    name: str
    count: int
    scalars: list[tuple[str, str]]  # (property name, numpy type) in file order
    lists: list[tuple[str, str, str]]  # (name, count type, item type)


def _header(data: bytes, path: Path) -> tuple[str, list[_Element], int] | None:
    end = data.find(b"end_header", 0, MAX_HEADER)
    if not data.startswith(b"ply") or end < 0:
        return None
    body = data.find(b"\n", end) + 1
    if body <= 0:
        raise InputError("PLY header has no line end after 'end_header'", path)
    fmt, elements = "", []
    for raw in data[:end].decode("ascii", "replace").splitlines()[1:]:
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append(_Element(words[1], int(words[2]), [], []))
        elif words[0] == "property" and elements and len(words) == 3 and words[1] in _TYPES:
            elements[-1].scalars.append((words[2], _TYPES[words[1]]))
        elif (words[0] == "property" and elements and len(words) == 5 and words[1] == "list"
              and words[2] in _TYPES and words[3] in _TYPES):
            elements[-1].lists.append((words[4], _TYPES[words[2]], _TYPES[words[3]]))
        else:
            return None  # something this reader does not know: trimesh's turn
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    return (order, elements, body) if order else None


def read_ply(path: str | Path, data: bytes) -> PlyMesh | None:
    """The mesh of a binary PLY's bytes ``data``, or None if its layout is not one read here."""
    path = Path(path)
    head = _header(data, path)
    if head is None:
        return None
    order, elements, offset = head
    verts = faces = strips = None
    for el in elements:
        if el.name == "vertex":
            if el.lists:
                return None
            dtype = np.dtype([(n, order + t) for n, t in el.scalars])
            verts, offset = _view(data, offset, dtype, el.count, path, el.name), offset + dtype.itemsize * el.count
        elif el.name in ("face", "tristrips") and len(el.lists) == 1 and not el.scalars:
            got = _list_element(data, offset, el, order, path)
            if got is None:
                return None
            if el.name == "face":
                faces = got
            else:
                strips = got
            break  # what follows the faces (edges, materials) is not needed
        elif not el.lists:
            offset += np.dtype([(n, order + t) for n, t in el.scalars]).itemsize * el.count
        else:
            return None
    if verts is None or (faces is None and strips is None):
        return None
    names = verts.dtype.names
    if not {"x", "y", "z"} <= set(names):
        raise InputError("PLY vertices have no x, y, z properties", path)
    positions = _columns(verts, ("x", "y", "z"))
    normals = _columns(verts, ("nx", "ny", "nz")) if {"nx", "ny", "nz"} <= set(names) else None
    uvs = next((_columns(verts, uv) for uv in _UV_NAMES if set(uv) <= set(names)), None)
    tris = faces if faces is not None else strip_triangles(strips.ravel())
    return PlyMesh(positions, tris, normals, uvs)


def _view(data: bytes, offset: int, dtype: np.dtype, count: int, path: Path, what: str) -> np.ndarray:
    need = offset + dtype.itemsize * count
    if need > len(data):
        raise InputError(
            f"PLY is shorter than its header says ({what}: needs {need:,} bytes, the file has "
            f"{len(data):,})", path)
    return np.frombuffer(data, dtype, count, offset)


def _columns(rec: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    out = np.empty((len(rec), len(names)), np.float64)
    for j, n in enumerate(names):
        out[:, j] = rec[n]
    return out


def _list_element(data: bytes, offset: int, el: _Element, order: str, path: Path):
    """Int64 items of a list element whose records all have the first one's k (triangles for
    faces), or None for records of mixed size."""
    _, count_t, item_t = el.lists[0]
    if el.count == 0:
        return np.zeros((0, 3), np.int64)
    k = int(_view(data, offset, np.dtype(order + count_t), 1, path, el.name)[0])
    if el.name == "face" and k < 3:
        return None
    smallest = np.dtype([("n", order + count_t), ("i", order + item_t, (3 if el.name == "face" else 0,))])
    _view(data, offset, smallest, el.count, path, el.name)  # even all-triangle records must fit
    dtype = np.dtype([("n", order + count_t), ("i", order + item_t, (k,))])
    if offset + dtype.itemsize * el.count > len(data):
        return None  # records of other sizes: trimesh reads those
    rec = np.frombuffer(data, dtype, el.count, offset)
    if (rec["n"] != k).any():
        return None  # polygons of mixed size
    items = rec["i"].astype(np.int64)
    if el.name == "face" and k > 3:  # fan-triangulate: corners (0, j, j + 1)
        j = np.arange(1, k - 1)
        items = np.stack([np.repeat(items[:, :1], k - 2, 1), items[:, j], items[:, j + 1]], 2)
    if el.name == "face" and k > 3:
        items = items.reshape(-1, 3)
    return items  # (faces, 3) for faces; (strips, k) for tristrips


def strip_triangles(strip: np.ndarray) -> np.ndarray:
    """Triangles of triangle strips separated by -1: (s[i], s[i+1], s[i+2]), every second one
    flipped so all keep the strip's winding; triangles with a repeated corner are dropped."""
    strip = np.asarray(strip, np.int64)
    if len(strip) < 3:
        return np.zeros((0, 3), np.int64)
    a, b, c = strip[:-2], strip[1:-1], strip[2:]
    # parity restarts after each -1: position inside its strip
    restart = np.flatnonzero(strip == -1)
    pos = np.arange(len(strip))
    start = np.zeros(len(strip), np.int64)
    start[restart[restart + 1 < len(strip)] + 1] = restart[restart + 1 < len(strip)] + 1
    start = np.maximum.accumulate(start)
    odd = ((pos - start)[:-2] % 2).astype(bool)
    keep = (a >= 0) & (b >= 0) & (c >= 0) & (a != b) & (b != c) & (a != c)
    tri = np.stack([np.where(odd, b, a), np.where(odd, a, b), c], 1)
    return tri[keep]
