"""Lay a web model out with EXT_meshopt_compression streams, in one of the extension's two forms.

- required (default): each compressible view points at a *fallback buffer* that holds no data
  (``extensions.EXT_meshopt_compression.fallback``, no uri) and its stream lives in the BIN
  chunk; the extension is in ``extensionsRequired`` (a loader without a decoder refuses the file).
- fallback: the plain bytes stay in the BIN chunk too and the extension is only *used*; a loader
  without it reads the plain views, one with it reads the streams.

A view is compressed when it holds vertex data (ATTRIBUTES, byteStride a multiple of 4) or one
primitive's indices (TRIANGLES; INDICES for other modes), and only when the stream is smaller.
The result is a GltfModel whose doc already has ``bufferViews`` / ``buffers`` and whose blobs are
the BIN chunk in order (texprep.gltf.encode writes it as it is).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from texprep.gltf.model import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, TYPE_WIDTH, Blob, GltfModel

ALIGN = 4


@dataclass(frozen=True)
class Stream:
    data: bytes
    mode: str
    count: int
    stride: int
    filter: str = "NONE"


def _view_users(model: GltfModel) -> dict[int, list[dict[str, Any]]]:
    users: dict[int, list[dict[str, Any]]] = {}
    for acc in model.doc.get("accessors", []):
        if "bufferView" in acc:
            users.setdefault(acc["bufferView"], []).append(acc)
    return users


def _triangle_indices(model: GltfModel) -> set[int]:
    out = set()
    for mesh in model.doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            if prim.get("mode", 4) == 4 and isinstance(prim.get("indices"), int):
                out.add(prim["indices"])
    return out


def _unit_byte_views(model: GltfModel) -> set[int]:
    """Views holding one primitive's NORMAL or TANGENT as normalized BYTE, 4 bytes a vertex."""
    accessors = model.doc.get("accessors", [])
    out = set()
    for mesh in model.doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            for name in ("NORMAL", "TANGENT"):
                acc = accessors[prim["attributes"][name]] if name in prim.get("attributes", {}) else None
                if acc and acc.get("componentType") == 5120 and acc.get("normalized") and "bufferView" in acc \
                        and model.blobs[acc["bufferView"]].nbytes == 4 * acc["count"]:
                    out.add(acc["bufferView"])
    return out


def octahedral(model: GltfModel, i: int) -> tuple[bytes, float]:
    """(the OCTAHEDRAL filter's input for unit-vector view ``i``, largest angle it moves a vector, deg).

    The view's bytes become what the decoder gives back (so the fallback form's plain data and
    the stream agree), quantized normals moved by at most the returned angle (8-bit octahedral).
    """
    import numpy as np

    from texprep.gltf.quantize import max_angle_deg
    from texprep.web.meshopt import decode, encode, encode_oct

    q = np.frombuffer(bytes(model.blobs[i].as_buffer()), np.int8).reshape(-1, 4).astype(np.float64)
    v = q[:, :3] / 127.0
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
    filtered = encode_oct(np.column_stack([v, q[:, 3] / 127.0]))
    data = encode(filtered, "ATTRIBUTES", len(q), 4)
    back = np.frombuffer(decode(data, "ATTRIBUTES", len(q), 4, "OCTAHEDRAL"), np.int8).reshape(-1, 4)
    model.blobs[i] = Blob(back.copy(), model.blobs[i].target, model.blobs[i].stride)
    return data, max_angle_deg(q[:, :3], back[:, :3].astype(np.float64))


def streams(model: GltfModel, filters: bool = True) -> dict[int, Stream]:
    """blob index -> its meshopt stream, for the views worth compressing (normals and tangents
    through the OCTAHEDRAL filter when ``filters``; the angle it adds is in model.stats)."""
    from texprep.gltf.model import COMPONENT_DTYPE
    from texprep.web.meshopt import encode

    users = _view_users(model)
    accessors = model.doc.get("accessors", [])
    tri = {accessors[i]["bufferView"] for i in _triangle_indices(model) if "bufferView" in accessors[i]}
    units = _unit_byte_views(model) if filters else set()
    out: dict[int, Stream] = {}
    for i, blob in enumerate(model.blobs):
        accs = users.get(i, [])
        if len(accs) != 1 or accs[0].get("byteOffset", 0) or blob.nbytes < 64:
            continue
        acc = accs[0]
        elem = COMPONENT_DTYPE[acc["componentType"]].itemsize * TYPE_WIDTH[acc["type"]]
        stride = blob.stride or elem
        count = acc["count"]
        if count * stride != blob.nbytes:
            continue
        if blob.target == ELEMENT_ARRAY_BUFFER or i in tri:
            if stride not in (2, 4):
                continue
            mode = "TRIANGLES" if i in tri and count % 3 == 0 else "INDICES"
        elif stride % 4 == 0 and stride <= 256:
            mode = "ATTRIBUTES"
        else:
            continue
        if i in units:
            data, angle = octahedral(model, i)
            model.stats["octahedral_max_deg"] = max(model.stats.get("octahedral_max_deg", 0.0), angle)
            out[i] = Stream(data, mode, count, stride, "OCTAHEDRAL")
            continue
        data = encode(blob.as_buffer(), mode, count, stride)
        if len(data) < blob.nbytes:
            out[i] = Stream(data, mode, count, stride)
    return out


def lay_out(model: GltfModel, compressed: dict[int, Stream], fallback: bool) -> GltfModel:
    """The laid-out model: bufferViews, buffers (BIN + the fallback buffer) and the BIN pieces."""
    pieces: list[Blob] = []
    offset = 0

    def put(data) -> int:
        nonlocal offset
        at = offset
        blob = data if isinstance(data, Blob) else Blob(data)
        pieces.append(blob)
        offset += blob.nbytes
        if offset % ALIGN:
            pieces.append(Blob(b"\0" * (-offset % ALIGN)))
            offset += -offset % ALIGN
        return at

    views: list[dict[str, Any]] = []
    fallback_len = 0
    for i, blob in enumerate(model.blobs):
        view: dict[str, Any] = {"byteLength": blob.nbytes}
        if blob.target is not None:
            view["target"] = blob.target
        if blob.stride is not None:
            view["byteStride"] = blob.stride
        stream = compressed.get(i)
        if stream is None or fallback:
            view.update(buffer=0, byteOffset=put(blob))
        else:
            view.update(buffer=1, byteOffset=fallback_len)
            fallback_len += blob.nbytes + (-blob.nbytes % ALIGN)
        if stream is not None:
            ext = {"buffer": 0, "byteOffset": put(stream.data), "byteLength": len(stream.data),
                   "byteStride": stream.stride, "count": stream.count, "mode": stream.mode}
            if stream.filter != "NONE":
                ext["filter"] = stream.filter
            if stream.mode == "ATTRIBUTES" and "byteStride" not in view and blob.target == ARRAY_BUFFER:
                view["byteStride"] = stream.stride  # vertex views state their stride under the extension
            view.setdefault("extensions", {})["EXT_meshopt_compression"] = ext
        views.append(view)
    doc = dict(model.doc)
    doc["bufferViews"] = views
    doc["buffers"] = [{"byteLength": offset}]
    if compressed and not fallback:
        doc["buffers"].append({"byteLength": fallback_len, "extensions": {"EXT_meshopt_compression": {"fallback": True}}})
    if compressed:
        for key in ("extensionsUsed", *(() if fallback else ("extensionsRequired",))):
            doc[key] = [*doc.get(key, []), "EXT_meshopt_compression"]
    return GltfModel(doc=doc, blobs=pieces, stats=model.stats)
