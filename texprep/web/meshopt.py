"""EXT_meshopt_compression streams through the meshoptimizer package (zeux's codec, not a port).

``encode`` / ``decode`` turn one bufferView's bytes into the extension's stream and back
(modes ATTRIBUTES, TRIANGLES, INDICES; filters OCTAHEDRAL, QUATERNION, EXPONENTIAL on decode,
OCTAHEDRAL on encode); ``reorder`` is the vertex-cache then vertex-fetch optimisation that
makes the streams small. Every size is checked before anything is allocated.
"""

from __future__ import annotations

import ctypes

import numpy as np

from texprep.web.deps import meshopt_lib, meshoptimizer

EXTENSION = "EXT_meshopt_compression"
MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
FILTERS = ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL")
# a stream never decodes to more than this many times its own size (the vertex codec's best case
# is about 1/32 of a byte per byte on constant data; indices of a cached strip about 1/8)
MAX_EXPANSION = 256
MAX_DECODED_BYTES = 1 << 31


class StreamError(ValueError):
    """A stream or its declared sizes do not fit the extension (the caller names the file)."""


def _bytes_ptr(data) -> tuple[np.ndarray, ctypes.POINTER(ctypes.c_ubyte)]:
    arr = np.frombuffer(data, np.uint8) if not isinstance(data, np.ndarray) else data.view(np.uint8).reshape(-1)
    arr = np.ascontiguousarray(arr)
    return arr, arr.ctypes.data_as(ctypes.POINTER(ctypes.c_ubyte))


def check_sizes(mode: str, count: int, stride: int, filt: str, source_len: int) -> int:
    """The decoded byte size of a stream, or StreamError naming the rule it breaks."""
    if mode not in MODES:
        raise StreamError(f"mode {mode!r} is not one of {', '.join(MODES)}")
    if filt not in FILTERS:
        raise StreamError(f"filter {filt!r} is not one of {', '.join(FILTERS)}")
    if not isinstance(count, int) or not isinstance(stride, int) or count < 0 or stride <= 0:
        raise StreamError(f"count {count!r} / byteStride {stride!r} must be positive integers")
    if mode == "ATTRIBUTES" and (stride % 4 or stride > 256):
        raise StreamError(f"ATTRIBUTES byteStride {stride} must be a multiple of 4, at most 256")
    if mode != "ATTRIBUTES" and stride not in (2, 4):
        raise StreamError(f"{mode} byteStride {stride} must be 2 or 4")
    if mode == "TRIANGLES" and count % 3:
        raise StreamError(f"TRIANGLES count {count} is not a multiple of 3")
    if filt != "NONE" and mode != "ATTRIBUTES":
        raise StreamError(f"filter {filt} applies only to ATTRIBUTES")
    if filt == "OCTAHEDRAL" and stride not in (4, 8) or filt == "QUATERNION" and stride != 8:
        raise StreamError(f"filter {filt} cannot have byteStride {stride}")
    size = count * stride
    if size > MAX_DECODED_BYTES or size > MAX_EXPANSION * source_len + (1 << 16):
        raise StreamError(f"{count:,} elements of {stride} bytes cannot come from a {source_len:,}-byte stream")
    return size


def decode(source, mode: str, count: int, stride: int, filt: str = "NONE") -> bytes:
    """The ``count * stride`` bytes a stream decodes to (filters applied), or StreamError."""
    size = check_sizes(mode, count, stride, filt, len(source))
    lib = meshopt_lib()
    src, src_ptr = _bytes_ptr(source)
    out = np.zeros(size, np.uint8)
    fn = {"ATTRIBUTES": lib.meshopt_decodeVertexBuffer, "TRIANGLES": lib.meshopt_decodeIndexBuffer,
          "INDICES": lib.meshopt_decodeIndexSequence}[mode]
    if count and fn(out.ctypes.data_as(ctypes.c_void_p), count, stride, src_ptr, len(src)) != 0:
        raise StreamError(f"the {mode} stream does not decode to {count:,} x {stride} bytes")
    if filt != "NONE" and count:
        name = {"OCTAHEDRAL": "Oct", "QUATERNION": "Quat", "EXPONENTIAL": "Exp"}[filt]
        f = getattr(lib, f"meshopt_decodeFilter{name}")
        f.argtypes, f.restype = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t], None
        f(out.ctypes.data_as(ctypes.c_void_p), count, stride)
    return out.tobytes()


def encode(data, mode: str, count: int, stride: int) -> bytes:
    """One view's bytes (``count`` elements of ``stride`` bytes) as a meshopt stream of ``mode``."""
    mo = meshoptimizer()
    check_sizes(mode, count, stride, "NONE", count * stride)
    raw = np.frombuffer(data, np.uint8) if not isinstance(data, np.ndarray) else np.ascontiguousarray(data).view(np.uint8)
    if mode == "ATTRIBUTES":
        return mo.encode_vertex_buffer(raw.reshape(count, stride), count, stride)
    indices = np.frombuffer(raw.tobytes(), "<u2" if stride == 2 else "<u4").astype(np.uint32)
    n = int(indices.max()) + 1 if len(indices) else 0
    if mode == "TRIANGLES":
        return mo.encode_index_buffer(indices, len(indices), n)
    return mo.encode_index_sequence(indices, len(indices), n)


def encode_oct(vectors: np.ndarray) -> np.ndarray:
    """Unit xyz (+ w in the 4th column, if any) as the OCTAHEDRAL filter's 8-bit input, (n, 4) int8.

    The decoder (``decode(..., "OCTAHEDRAL")``) turns these into normalized BYTE xyzw again.
    """
    lib = meshopt_lib()
    v = np.zeros((len(vectors), 4), np.float32)
    v[:, : vectors.shape[1]] = vectors
    out = np.zeros((len(v), 4), np.int8)
    f = lib.meshopt_encodeFilterOct
    f.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_int, ctypes.c_void_p]
    f.restype = None
    if len(v):
        f(out.ctypes.data_as(ctypes.c_void_p), len(v), 4, 8, v.ctypes.data_as(ctypes.c_void_p))
    return out


def reorder(indices: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Vertex-cache order of the triangles, then vertex-fetch order of the vertices.

    Returns (new indices, remap: old vertex -> new vertex or -1 if unused, new vertex count).
    """
    mo = meshoptimizer()
    idx = np.ascontiguousarray(indices.reshape(-1), np.uint32)
    cached = np.zeros_like(idx)
    if len(idx):
        mo.optimize_vertex_cache(cached, idx, len(idx), n_vertices)
    remap = np.zeros(n_vertices, np.uint32)
    unique = mo.optimize_vertex_fetch_remap(remap, cached, len(cached), n_vertices) if len(idx) else 0
    remap64 = remap.astype(np.int64)
    remap64[remap == 0xFFFFFFFF] = -1
    return remap64[cached], remap64, int(unique)
