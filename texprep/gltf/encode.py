"""Encode: lay a GltfModel out as a GLB (header, JSON chunk, BIN chunk), byte for byte fixed.

Our own encoder rather than pygltflib: the layout is a few lines, it never copies the
arrays more than once, and nothing in it (key order, padding, floats) can vary between runs.
"""

from __future__ import annotations

import json
import struct
from typing import Any

from texprep.errors import TexprepError
from texprep.gltf.model import GltfModel

GLB_MAGIC = b"glTF"
GLB_VERSION = 2
CHUNK_JSON = 0x4E4F534A  # "JSON"
CHUNK_BIN = 0x004E4942  # "BIN\0"
ALIGN = 4  # every view starts 4-aligned: covers all component sizes and vertex alignment


def _pad(n: int) -> int:
    return -n % ALIGN


def layout(model: GltfModel) -> tuple[list[dict[str, Any]], list[memoryview | bytes], int]:
    """Assign each blob a bufferView; return (views, BIN pieces incl. padding, BIN length)."""
    views: list[dict[str, Any]] = []
    pieces: list[memoryview | bytes] = []
    offset = 0
    for blob in model.blobs:
        view: dict[str, Any] = {"buffer": 0, "byteOffset": offset, "byteLength": blob.nbytes}
        if blob.target is not None:
            view["target"] = blob.target
        if blob.stride is not None:
            view["byteStride"] = blob.stride
        views.append(view)
        pieces.append(blob.as_buffer())
        offset += blob.nbytes
        if _pad(offset):
            pieces.append(b"\0" * _pad(offset))  # BIN padding is zeros (GLB spec)
            offset += _pad(offset)
    return views, pieces, offset


def json_chunk(doc: dict[str, Any]) -> bytes:
    """Canonical JSON: sorted keys, no spaces, no NaN; padded with spaces (GLB spec)."""
    text = json.dumps(
        doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    )
    data = text.encode("utf-8")
    return data + b" " * _pad(len(data))


def glb_pieces(model: GltfModel) -> list[memoryview | bytes]:
    """The GLB as a list of byte pieces (write them in order; join them for one ``bytes``)."""
    if "buffers" in model.doc:  # laid out already (texprep/web/layout.py): the blobs are the BIN chunk
        doc, views = model.doc, model.doc["bufferViews"]
        bin_pieces, bin_length = [b.as_buffer() for b in model.blobs], sum(b.nbytes for b in model.blobs)
    else:
        views, bin_pieces, bin_length = layout(model)
        doc = dict(model.doc)
    if views and "buffers" not in doc:
        doc["bufferViews"] = views
        doc["buffers"] = [{"byteLength": bin_length}]
    js = json_chunk(doc)
    total = 12 + 8 + len(js) + (8 + bin_length if views else 0)
    if total >= 2**32:
        raise TexprepError(f"GLB would be {total} bytes; the format stops at 4 GiB")
    out: list[memoryview | bytes] = [
        struct.pack("<4sII", GLB_MAGIC, GLB_VERSION, total),
        struct.pack("<II", len(js), CHUNK_JSON),
        js,
    ]
    if views:
        out.append(struct.pack("<II", bin_length, CHUNK_BIN))
        out.extend(bin_pieces)
    return out


def encode_glb(model: GltfModel) -> bytes:
    """The GLB bytes of ``model``; equal models give equal bytes."""
    return b"".join(glb_pieces(model))
