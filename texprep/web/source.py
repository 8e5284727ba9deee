"""Any .glb / .gltf as a GltfModel: one blob per bufferView, meshopt views decoded, images embedded.

Read through texprep/gltf/read.py (every bound checked before allocation); external images are
read only from inside the glTF's folder and embedded, so the output is one self-contained glb.
"""

from __future__ import annotations

import base64
import binascii
from pathlib import Path
from typing import Any

from texprep.errors import InputError
from texprep.gltf.model import Blob, GltfModel


def _mime(data: bytes) -> str | None:
    if data[:4] == b"\x89PNG":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    if data[4:12] in (b"ftypavif", b"ftypavis"):
        return "image/avif"
    return None


def load_model(path: str | Path, max_bytes: int | None = None) -> GltfModel:
    """The document of ``path`` with ``bufferViews``/``buffers`` turned into blobs (GltfModel)."""
    from texprep.geometry.validate import check_file_size
    from texprep.gltf.read import Buffers, read_document, resolve_uri
    from texprep.web.decode import MESHOPT, meshopt_of, view_bytes

    path = Path(path)
    doc, bin_chunk = read_document(path, max_bytes)
    buffers = Buffers(doc, bin_chunk, path, max_bytes)
    views = doc.get("bufferViews", [])
    if not isinstance(views, list):
        raise InputError("bufferViews must be a list", path)
    model = GltfModel(doc={k: v for k, v in doc.items() if k not in ("buffers", "bufferViews")})
    for i, view in enumerate(views):
        if not isinstance(view, dict):
            raise InputError(f"bufferView {i} is not an object", path)
        if meshopt_of(view) is not None:
            data = bytes(view_bytes(doc, i, buffers, path))
        else:
            buf = buffers[view.get("buffer")] if isinstance(view.get("buffer"), int) else None
            off, length = view.get("byteOffset", 0), view.get("byteLength")
            if buf is None or not isinstance(off, int) or not isinstance(length, int) or off < 0 or length < 0 \
                    or off + length > len(buf):
                raise InputError(f"bufferView {i}: its bytes do not lie inside its buffer", path)
            data = bytes(buf[off:off + length])
        stride = view.get("byteStride")
        model.blobs.append(Blob(data, view.get("target"), stride if isinstance(stride, int) else None))
    for i, image in enumerate(model.doc.get("images", []) or []):
        uri = image.get("uri") if isinstance(image, dict) else None
        if uri is None:
            continue
        if uri.startswith("data:"):
            try:
                data = base64.b64decode(uri.partition(",")[2], validate=True)
            except (binascii.Error, ValueError):
                raise InputError(f"image {i}: its data: URI is not valid base64", path) from None
        else:
            file = resolve_uri(uri, path, f"image {i}")
            check_file_size(file, max_bytes)
            try:
                data = file.read_bytes()
            except OSError as exc:
                raise InputError(f"cannot read image {uri!r}: {exc.strerror}", path) from exc
        mime = _mime(data)
        if mime is None:
            raise InputError(f"image {i} ({uri[:40]!r}) is not a PNG, JPEG, WebP or AVIF", path)
        image.pop("uri")
        image.update(bufferView=model.add_blob(data), mimeType=mime)
    for key in ("extensionsUsed", "extensionsRequired"):
        if key in model.doc:
            model.doc[key] = [e for e in model.doc[key] if e not in MESHOPT]
    return model


def accessor_array(model: GltfModel, index: int) -> Any:
    """Accessor ``index`` of a loaded model as a (count, width) array of its own component type."""
    import numpy as np

    from texprep.gltf.model import COMPONENT_DTYPE, TYPE_WIDTH

    acc = model.doc["accessors"][index]
    if "sparse" in acc or "bufferView" not in acc:
        raise InputError(f"accessor {index}: sparse or view-less accessors are not supported by optimize")
    dtype = COMPONENT_DTYPE[acc["componentType"]]
    width = TYPE_WIDTH[acc["type"]]
    blob = model.blobs[acc["bufferView"]]
    elem = dtype.itemsize * width
    stride = blob.stride or elem
    count, off = acc["count"], acc.get("byteOffset", 0)
    if count and off + stride * (count - 1) + elem > blob.nbytes:
        raise InputError(f"accessor {index}: {count:,} elements run past its bufferView")
    if not count:
        return np.zeros((0, width), dtype)
    raw = blob.data if isinstance(blob.data, bytes) else blob.data.tobytes()
    return np.ndarray((count, width), dtype, raw, off, (stride, dtype.itemsize)).copy()
