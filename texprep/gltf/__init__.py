"""glTF 2.0 output: gather (Asset -> GltfModel) kept apart from encode (GltfModel -> GLB).

Also a minimal reader of single-mesh .glb/.gltf files, for round trips and tests.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np

from texprep.atomic import atomic_path
from texprep.errors import InputError
from texprep.gltf.encode import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC, encode_glb, glb_pieces
from texprep.gltf.gather import gather
from texprep.gltf.model import COMPONENT_DTYPE, TYPE_WIDTH, GltfModel
from texprep.types import Asset, Mesh

__all__ = ["GltfModel", "encode_glb", "gather", "read_glb", "write_glb"]


def write_glb(asset: Asset, path: str | Path) -> Path:
    """Gather + encode ``asset`` and write it atomically to ``path``."""
    pieces = glb_pieces(gather(asset))
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.writelines(pieces)  # streamed: no joined copy of the whole file in memory
    return Path(path)


def read_glb(path: str | Path) -> Mesh:
    """Read the one mesh primitive of a .glb/.gltf: positions, normals, tangents, uvs, indices.

    Node transforms are ignored; uvs come back with v flipped to the bottom-left origin.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read glTF: {exc.strerror}", path) from exc
    doc, bin_chunk = _split_glb(raw, path) if raw[:4] == GLB_MAGIC else (_json(raw, path), None)
    meshes = doc.get("meshes", [])
    if len(meshes) != 1 or len(meshes[0].get("primitives", [])) != 1:
        raise InputError("read_glb reads files with exactly one mesh of one primitive", path)
    prim = meshes[0]["primitives"][0]
    if prim.get("mode", 4) != 4:
        raise InputError(f"primitive mode {prim['mode']} is not TRIANGLES", path)
    buffers = [_buffer(b, i, bin_chunk, path) for i, b in enumerate(doc.get("buffers", []))]
    attrs = prim["attributes"]

    def get(name: str) -> np.ndarray | None:
        return _accessor(doc, attrs[name], buffers, path) if name in attrs else None

    positions = get("POSITION")
    if positions is None:
        raise InputError("primitive has no POSITION", path)
    if "indices" in prim:
        indices = _accessor(doc, prim["indices"], buffers, path).reshape(-1, 3)
    else:
        indices = np.arange(len(positions)).reshape(-1, 3)
    uvs = get("TEXCOORD_0")
    if uvs is not None:
        uvs = np.column_stack([uvs[:, 0], 1.0 - uvs[:, 1]])  # back to bottom-left origin
    return Mesh(
        positions=positions,
        indices=indices,
        normals=get("NORMAL"),
        uvs=uvs,
        tangents=get("TANGENT"),
        name=meshes[0].get("name") or "mesh",
    )


def _json(data: bytes, path: Path) -> dict[str, Any]:
    try:
        return json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not a glTF file (bad JSON: {exc})", path) from exc


def _split_glb(raw: bytes, path: Path) -> tuple[dict[str, Any], memoryview | None]:
    """(JSON document, BIN chunk) of a GLB container."""
    if len(raw) < 12:
        raise InputError(f"truncated GLB ({len(raw)} bytes, the header alone is 12)", path)
    _, version, length = struct.unpack_from("<4sII", raw, 0)
    if version != 2 or length > len(raw):
        raise InputError(f"GLB version {version} / length {length} not supported", path)
    doc, bin_chunk, pos = None, None, 12
    while pos + 8 <= length:
        size, kind = struct.unpack_from("<II", raw, pos)
        chunk = memoryview(raw)[pos + 8 : pos + 8 + size]
        if kind == CHUNK_JSON and doc is None:
            doc = _json(bytes(chunk), path)
        elif kind == CHUNK_BIN and bin_chunk is None:
            bin_chunk = chunk
        pos += 8 + size
    if doc is None:
        raise InputError("GLB has no JSON chunk", path)
    return doc, bin_chunk


def _buffer(buf: dict[str, Any], i: int, bin_chunk: memoryview | None, path: Path) -> memoryview:
    uri = buf.get("uri")
    if uri is None:
        if i != 0 or bin_chunk is None:
            raise InputError(f"buffer {i} has no uri and no GLB BIN chunk", path)
        return bin_chunk
    if uri.startswith("data:"):
        return memoryview(base64.b64decode(uri.split(",", 1)[1]))
    try:
        return memoryview((path.parent / unquote(uri)).read_bytes())
    except OSError as exc:
        raise InputError(f"cannot read buffer {uri!r}: {exc.strerror}", path) from exc


def _accessor(doc: dict[str, Any], index: int, buffers: list[memoryview], path: Path) -> np.ndarray:
    """Accessor ``index`` as a float64/int64 (count, width) or (count,) array."""
    acc = doc["accessors"][index]
    if "sparse" in acc or "bufferView" not in acc:
        raise InputError(f"accessor {index}: sparse or view-less accessors are not supported", path)
    dtype = COMPONENT_DTYPE.get(acc["componentType"])
    if dtype is None:
        raise InputError(
            f"accessor {index}: component type {acc['componentType']} unsupported", path
        )
    view = doc["bufferViews"][acc["bufferView"]]
    width, count = TYPE_WIDTH[acc["type"]], acc["count"]
    stride = view.get("byteStride") or width * dtype.itemsize
    offset = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    try:
        arr = np.ndarray(
            (count, width), dtype, buffers[view["buffer"]], offset, (stride, dtype.itemsize)
        )
    except (TypeError, ValueError, IndexError) as exc:  # view runs past its (truncated) buffer
        raise InputError(f"accessor {index}: does not fit its buffer ({exc})", path) from None
    if dtype.kind == "f":
        out = arr.astype(np.float64)
    elif acc.get("normalized"):
        out = arr.astype(np.float64) / np.iinfo(dtype).max
    else:
        out = arr.astype(np.int64)
    return out[:, 0] if width == 1 else out
