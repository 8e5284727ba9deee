"""A small in-memory glTF model: the JSON document plus the binary blobs its views hold.

Gather fills it, encode lays it out. Byte offsets do not exist here: encode assigns them,
so gather never has to think about alignment or chunk layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# glTF enums (glTF 2.0 spec, section 5)
FLOAT = 5126
BYTE = 5120
SHORT = 5122
UNSIGNED_SHORT = 5123
UNSIGNED_INT = 5125
UNSIGNED_BYTE = 5121
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
TRIANGLES = 4
LINEAR = 9729
LINEAR_MIPMAP_LINEAR = 9987
REPEAT = 10497

COMPONENT_DTYPE = {
    FLOAT: np.dtype("<f4"),
    UNSIGNED_INT: np.dtype("<u4"),
    UNSIGNED_SHORT: np.dtype("<u2"),
    UNSIGNED_BYTE: np.dtype("u1"),
    SHORT: np.dtype("<i2"),
    BYTE: np.dtype("i1"),
}
TYPE_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


@dataclass(frozen=True)
class Blob:
    """The bytes of one bufferView: a contiguous array (zero-copy) or encoded image bytes."""

    data: np.ndarray | bytes
    target: int | None = None  # ARRAY_BUFFER / ELEMENT_ARRAY_BUFFER; None for images
    stride: int | None = None  # byteStride, only for rows padded past their elements (BYTE VEC3)

    @property
    def nbytes(self) -> int:
        return self.data.nbytes if isinstance(self.data, np.ndarray) else len(self.data)

    def as_buffer(self) -> memoryview:
        return memoryview(self.data).cast("B")


@dataclass
class GltfModel:
    """glTF JSON without ``buffers``/``bufferViews``; ``blobs[i]`` becomes bufferView ``i``.

    Accessors and images in ``doc`` name their view by ``bufferView`` = blob index and
    carry no ``byteOffset``: every blob gets a view of its own.
    """

    doc: dict[str, Any] = field(default_factory=dict)
    blobs: list[Blob] = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)  # gather's measurements (not written)

    def add_blob(self, data: np.ndarray | bytes, target: int | None = None, stride: int | None = None) -> int:
        if isinstance(data, np.ndarray):
            data = np.ascontiguousarray(data)
        self.blobs.append(Blob(data, target, stride))
        return len(self.blobs) - 1

    def append(self, key: str, item: dict[str, Any]) -> int:
        """Add ``item`` to the top-level array ``key``; return its index."""
        items = self.doc.setdefault(key, [])
        items.append(item)
        return len(items) - 1

    def add_accessor(
        self, array: np.ndarray, gl_type: str, target: int | None, minmax: bool = False,
        normalized: bool = False,
    ) -> int:
        """Store ``array`` (already in its final little-endian dtype) as view + accessor.

        Rows wider than ``gl_type`` (a VEC3 of bytes padded to 4) get a byteStride and the
        accessor reads the first components of each row.
        """
        component = next(c for c, dt in COMPONENT_DTYPE.items() if dt == array.dtype)
        width = TYPE_WIDTH[gl_type]
        padded = array.ndim == 2 and array.shape[1] > width
        view = self.add_blob(array, target, array.shape[1] * array.itemsize if padded else None)
        if padded:
            array = array[:, :width]
        acc: dict[str, Any] = {
            "bufferView": view,
            "componentType": component,
            "count": int(array.shape[0]) if gl_type != "SCALAR" else int(array.size),
            "type": gl_type,
        }
        if normalized:
            acc["normalized"] = True
        if minmax:
            flat = array.reshape(len(array), -1)
            # Python floats of the float32 values: exact, so the validator's comparison holds
            acc["min"] = [flat[:, k].min().item() for k in range(flat.shape[1])]  # per column: fast
            acc["max"] = [flat[:, k].max().item() for k in range(flat.shape[1])]
        return self.append("accessors", acc)
