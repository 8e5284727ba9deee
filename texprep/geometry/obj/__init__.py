"""A strict, vectorised Wavefront OBJ reader (v, vt, vn, f; groups and material names).

One grammar (grammar.py), two readers of it: a regular file is read in chunks without holding
its text (stream.py); anything else, and every error, by the general path (general.py). Both
make the mesh with assemble.py and give the same arrays (tests/test_readers_obj*.py).
"""

from __future__ import annotations

from pathlib import Path

from texprep.geometry.obj.general import parse, read_all
from texprep.geometry.obj.grammar import ObjMesh
from texprep.geometry.obj.stream import read_regular

__all__ = ["ObjMesh", "read_obj"]


def read_obj(path: str | Path, data: bytes | None = None, *, size: int | None = None) -> ObjMesh:
    """Parse an OBJ file (or its bytes ``data``); raise InputError naming the bad line.
    ``size``: the file's size as checked (one that changes while it is read is refused)."""
    path = Path(path)
    mesh = read_regular(path, data, size)  # a regular file, about 1 MB at a time
    if mesh is not None:
        return mesh
    return parse(path, read_all(path, size) if data is None else data)
