"""glTF 2.0 reading (.glb and .gltf + .bin): checked before anything is allocated.

``read_document`` opens the container: the file size is bounded first, a GLB's header length
must equal the file size, its chunks must lie inside the file and be 4-byte aligned, the JSON
is capped at MAX_JSON_BYTES. ``Buffers`` loads buffers lazily; an external uri must be a
relative path that stays inside the glTF's folder. ``accessor`` checks count x stride against
its bufferView and buffer before it makes an array. ``read_primitives`` walks the scene's node
hierarchy (matrix or TRS) and returns every triangle primitive with its world transform;
``read_glb`` reads a file's one primitive as a Mesh (its node's transform applied).
Quantized files (KHR_mesh_quantization, KHR_texture_transform on the textures) read as floats.
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import unquote, urlparse

import numpy as np

from texprep.errors import InputError
from texprep.geometry.validate import check_file_size
from texprep.gltf.encode import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC
from texprep.types import Mesh

MAX_JSON_BYTES = 64 << 20  # a GLB's JSON chunk; real files' JSON is kilobytes
MAX_NODE_VISITS = 100_000  # node instances in one scene (a shared-children DAG can explode)
# componentType -> little-endian dtype (glTF 2.0 section 3.6.2.2)
COMPONENTS = {
    5120: np.dtype("i1"),
    5121: np.dtype("u1"),
    5122: np.dtype("<i2"),
    5123: np.dtype("<u2"),
    5125: np.dtype("<u4"),
    5126: np.dtype("<f4"),
}
INDEX_COMPONENTS = (5121, 5123, 5125)
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
TRIANGLES, STRIP, FAN = 4, 5, 6
# required extensions that change how geometry is stored: we cannot read those files
UNREADABLE = ("KHR_draco_mesh_compression",)  # meshopt views decode in texprep/web/decode.py


@dataclass(frozen=True)
class Primitive:
    """One triangle primitive placed in the scene (``transform`` = its node's world matrix)."""

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uvs: np.ndarray | None  # bottom-left origin (v flipped back from glTF's top-left)
    tangents: np.ndarray | None
    transform: np.ndarray  # (4, 4)
    mesh_name: str
    material: int | None = None  # the primitive's index into the document's materials


def read_document(path: str | Path, max_bytes: int | None = None) -> tuple[dict[str, Any], memoryview | None]:
    """(JSON document, GLB BIN chunk or None) of a .glb / .gltf, every bound checked."""
    path = Path(path)
    size = check_file_size(path, max_bytes)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(size + 1)
    except OSError as exc:
        raise InputError(f"cannot read glTF: {exc.strerror}", path) from exc
    if len(raw) != size:
        raise InputError("file changed size while it was read", path)
    if raw[:4] == GLB_MAGIC:
        doc, bin_chunk = _split_glb(raw, path)
    elif path.suffix.lower() == ".glb":
        raise InputError("not a GLB file (it does not start with 'glTF')", path)
    else:
        doc, bin_chunk = _json(raw, path), None
    version = doc.get("asset", {}).get("version", "2.0") if isinstance(doc.get("asset"), dict) else "2.0"
    if not str(version).startswith("2"):
        raise InputError(f"glTF version {version} is not supported (only 2.x)", path)
    required = doc.get("extensionsRequired")
    blocked = [e for e in required if e in UNREADABLE] if isinstance(required, list) else []
    if blocked:
        raise InputError(f"compressed geometry ({', '.join(blocked)}) is not supported", path)
    return doc, bin_chunk


def _json(data: bytes | memoryview, path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        detail = exc.msg if isinstance(exc, json.JSONDecodeError) else type(exc).__name__
        raise InputError(f"not a glTF file (bad JSON: {detail})", path) from None
    if not isinstance(doc, dict):
        raise InputError("not a glTF file (its JSON is not an object)", path)
    return doc


def _split_glb(raw: bytes, path: Path) -> tuple[dict[str, Any], memoryview | None]:
    """(JSON document, BIN chunk) of a GLB container, its header and chunk table checked."""
    if len(raw) < 12:
        raise InputError(f"cannot parse GLB: truncated ({len(raw)} bytes, the header alone is 12)", path)
    _, version, length = struct.unpack_from("<4sII", raw, 0)
    if version != 2:
        raise InputError(f"cannot parse GLB: version {version} is not supported (only 2)", path)
    if length != len(raw):
        raise InputError(f"cannot parse GLB: its header says {length} bytes but the file has {len(raw)}", path)
    doc, bin_chunk, pos = None, None, 12
    while pos < length:
        if pos + 8 > length:
            raise InputError(f"cannot parse GLB: truncated chunk header at byte {pos}", path)
        size, kind = struct.unpack_from("<II", raw, pos)
        if size % 4:
            raise InputError(f"cannot parse GLB: chunk at byte {pos} has length {size}, not a multiple of 4", path)
        if pos + 8 + size > length:
            raise InputError(
                f"cannot parse GLB: chunk at byte {pos} ({size} bytes) runs past the end of the file ({length})", path
            )
        if pos == 12 and kind != CHUNK_JSON:
            raise InputError("cannot parse GLB: its first chunk is not JSON", path)
        if kind == CHUNK_JSON and doc is None:
            if size > MAX_JSON_BYTES:
                raise InputError(f"GLB JSON chunk is {size:,} bytes (limit {MAX_JSON_BYTES:,})", path)
            doc = _json(memoryview(raw)[pos + 8 : pos + 8 + size], path)
        elif kind == CHUNK_BIN and bin_chunk is None:
            bin_chunk = memoryview(raw)[pos + 8 : pos + 8 + size]
        pos += 8 + size
    if doc is None:
        raise InputError("cannot parse GLB: it has no JSON chunk", path)
    return doc, bin_chunk


def _list(doc: dict[str, Any], key: str) -> list[Any]:
    value = doc.get(key, [])
    return value if isinstance(value, list) else []


def _item(doc: dict[str, Any], key: str, index: Any, path: Path, what: str) -> dict[str, Any]:
    """``doc[key][index]`` as a dict, or InputError naming what referred to it."""
    items = _list(doc, key)
    if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
        raise InputError(f"{what} refers to {key[:-1]} {index!r}, the file has {len(items)}", path)
    item = items[index]
    if not isinstance(item, dict):
        raise InputError(f"{key[:-1]} {index} is not an object", path)
    return item


def _lookup(table: dict[Any, Any], key: Any) -> Any:
    """``table[key]`` or None, for any JSON value (lists and objects are not hashable)."""
    return table.get(key) if isinstance(key, (int, str)) and not isinstance(key, bool) else None


def _int(obj: dict[str, Any], key: str, default: int | None, path: Path, what: str) -> int:
    value = obj.get(key, default)
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise InputError(f"{what}: {key} must be a non-negative integer, got {value!r}", path)
    return value


class Buffers:
    """Buffers of a document, read on first use; external files stay inside ``path``'s folder."""

    def __init__(self, doc: dict[str, Any], bin_chunk: memoryview | None, path: Path,
                 max_bytes: int | None = None) -> None:
        self.doc, self.bin_chunk, self.path, self.max_bytes = doc, bin_chunk, path, max_bytes
        self.cache: dict[int, memoryview] = {}

    def __getitem__(self, i: int) -> memoryview:
        if i not in self.cache:
            self.cache[i] = self._load(i)
        return self.cache[i]

    def _load(self, i: int) -> memoryview:
        buf = _item(self.doc, "buffers", i, self.path, "a bufferView")
        length = _int(buf, "byteLength", None, self.path, f"buffer {i}")
        uri = buf.get("uri")
        if uri is None:
            if i != 0 or self.bin_chunk is None:
                raise InputError(f"buffer {i} has no uri and no GLB BIN chunk", self.path)
            data = self.bin_chunk
        elif not isinstance(uri, str):
            raise InputError(f"buffer {i}: uri is not a string", self.path)
        elif uri.startswith("data:"):
            head, _, body = uri.partition(",")
            if not head.endswith(";base64"):
                raise InputError(f"buffer {i}: only base64 data: URIs are supported", self.path)
            try:
                data = memoryview(base64.b64decode(body, validate=True))
            except (binascii.Error, ValueError):
                raise InputError(f"buffer {i}: its data: URI is not valid base64", self.path) from None
        else:
            file = resolve_uri(uri, self.path, f"buffer {i}")
            size = check_file_size(file, self.max_bytes)
            try:
                with open(file, "rb") as fh:
                    data = memoryview(fh.read(size))
            except OSError as exc:
                raise InputError(f"cannot read buffer {uri!r}: {exc.strerror}", self.path) from exc
        if len(data) < length:
            raise InputError(
                f"buffer {i} is {len(data):,} bytes but declares byteLength {length:,}", self.path
            )
        return data[:length]


def resolve_uri(uri: str, path: Path, what: str) -> Path:
    """The file a relative ``uri`` names, refused unless it lies inside ``path``'s folder."""
    parsed = urlparse(uri)
    rel = unquote(parsed.path)
    parts = PurePosixPath(rel.replace("\\", "/")).parts
    if parsed.scheme or parsed.netloc or rel.startswith(("/", "\\")) or ".." in parts or (
        len(rel) > 1 and rel[1] == ":"
    ):
        raise InputError(f"{what}: uri {uri!r} must be a relative path inside the glTF's folder", path)
    folder = path.parent.resolve()
    target = (folder / rel).resolve()
    if not target.is_relative_to(folder):  # a symlink pointing out of the folder
        raise InputError(f"{what}: uri {uri!r} leads outside the glTF's folder", path)
    if not target.is_file():
        raise InputError(f"{what}: file {uri!r} not found next to the glTF", path)
    return target


def accessor(doc: dict[str, Any], index: Any, buffers: Buffers, path: Path, what: str) -> np.ndarray:
    """Accessor ``index`` as float64 (normalized or float) or int64, shape (count, width)."""
    acc = _item(doc, "accessors", index, path, what)
    name = f"accessor {index}"
    if "sparse" in acc:
        raise InputError(f"{name}: sparse accessors are not supported", path)
    if "bufferView" not in acc:
        raise InputError(f"{name}: accessors without a bufferView are not supported", path)
    dtype = _lookup(COMPONENTS, acc.get("componentType"))
    width = _lookup(WIDTH, acc.get("type"))
    if dtype is None or width is None:
        raise InputError(
            f"{name}: componentType {acc.get('componentType')!r} / type {acc.get('type')!r} unsupported", path
        )
    count = _int(acc, "count", None, path, name)
    view = _item(doc, "bufferViews", acc["bufferView"], path, name)
    vname = f"bufferView {acc['bufferView']}"
    view_off = _int(view, "byteOffset", 0, path, vname)
    view_len = _int(view, "byteLength", None, path, vname)
    elem = width * dtype.itemsize
    stride = view.get("byteStride") or elem
    if not isinstance(stride, int) or stride < elem or stride > 252 or stride % 4 and stride != elem:
        raise InputError(f"{vname}: byteStride {stride!r} is invalid for {elem}-byte elements", path)
    off = _int(acc, "byteOffset", 0, path, name)
    need = 0 if count == 0 else off + stride * (count - 1) + elem
    if need > view_len:
        raise InputError(
            f"{name}: {count:,} elements of {elem} bytes (stride {stride}) need {need:,} bytes, "
            f"its bufferView has {view_len:,}",
            path,
        )
    from texprep.web.decode import meshopt_of, view_bytes

    if meshopt_of(view) is not None:  # EXT_meshopt_compression: the view's bytes, decoded
        buf, view_off = view_bytes(doc, acc["bufferView"], buffers, path), 0
    else:
        buf = buffers[_int(view, "buffer", None, path, vname)]
    if view_off + view_len > len(buf):
        raise InputError(
            f"{vname}: bytes {view_off:,}..{view_off + view_len:,} run past its buffer ({len(buf):,})",
            path,
        )
    if count == 0:
        return np.zeros((0, width), np.float64 if dtype.kind == "f" or acc.get("normalized") else np.int64)
    arr = np.ndarray((count, width), dtype, buf, view_off + off, (stride, dtype.itemsize))
    if dtype.kind == "f":
        return arr.astype(np.float64)
    if acc.get("normalized"):
        top = float(np.iinfo(dtype).max)
        return np.maximum(arr.astype(np.float64) / top, -1.0)
    return arr.astype(np.int64)


def _triangles(prim: dict[str, Any], doc: dict[str, Any], buffers: Buffers, n: int, path: Path,
               what: str) -> np.ndarray | None:
    """(F, 3) triangles of a primitive (strips and fans converted), None for points / lines."""
    mode = prim.get("mode", TRIANGLES)
    if mode not in (TRIANGLES, STRIP, FAN):
        return None
    if "indices" in prim:
        acc = _item(doc, "accessors", prim["indices"], path, what)
        if _lookup(dict.fromkeys(INDEX_COMPONENTS, 1), acc.get("componentType")) is None or acc.get("type") != "SCALAR":
            raise InputError(f"{what}: indices must be unsigned SCALAR integers", path)
        idx = accessor(doc, prim["indices"], buffers, path, what)[:, 0]
        if len(idx) and int(idx.max()) >= n:
            raise InputError(
                f"{what}: index {int(idx.max())} is past the last vertex (it has {n})", path
            )
    else:
        idx = np.arange(n, dtype=np.int64)
    if mode == TRIANGLES:
        if len(idx) % 3:
            raise InputError(f"{what}: {len(idx)} indices is not a whole number of triangles", path)
        return idx.reshape(-1, 3)
    if len(idx) < 3:
        return np.zeros((0, 3), np.int64)
    i = np.arange(len(idx) - 2)
    if mode == FAN:
        return np.stack([np.full(len(i), idx[0]), idx[i + 1], idx[i + 2]], axis=1)
    odd = i % 2 == 1  # every other strip triangle is wound the other way round
    a, b = np.where(odd, idx[i + 1], idx[i]), np.where(odd, idx[i], idx[i + 1])
    return np.stack([a, b, idx[i + 2]], axis=1)


def _primitive(doc: dict[str, Any], mesh_i: int, prim_i: int, buffers: Buffers, path: Path,
               transform: np.ndarray) -> Primitive | None:
    mesh = _item(doc, "meshes", mesh_i, path, "a node")
    prims = mesh.get("primitives")
    if not isinstance(prims, list) or not isinstance(prims[prim_i], dict):
        raise InputError(f"mesh {mesh_i}: primitives must be a list of objects", path)
    prim = prims[prim_i]
    what = f"mesh {mesh_i} primitive {prim_i}"
    attrs = prim.get("attributes")
    if not isinstance(attrs, dict) or "POSITION" not in attrs:
        raise InputError(f"{what} has no POSITION", path)

    def get(name: str, width: int) -> np.ndarray | None:
        if name not in attrs:
            return None
        arr = accessor(doc, attrs[name], buffers, path, f"{what} {name}")
        if arr.shape[1] != width:
            raise InputError(f"{what}: {name} has {arr.shape[1]} components, needs {width}", path)
        return arr

    positions = get("POSITION", 3)
    assert positions is not None
    faces = _triangles(prim, doc, buffers, len(positions), path, what)
    if faces is None:
        return None
    out = {"NORMAL": get("NORMAL", 3), "TEXCOORD_0": get("TEXCOORD_0", 2), "TANGENT": get("TANGENT", 4)}
    for name, arr in out.items():
        if arr is not None and len(arr) != len(positions):
            raise InputError(f"{what}: {name} has {len(arr)} values for {len(positions)} vertices", path)
    for name in ("NORMAL", "TANGENT"):
        if out[name] is not None and _integer(doc, attrs[name]):
            out[name] = _unit_xyz(out[name])  # decoded bytes/shorts are unit only to a step
    material = prim.get("material") if isinstance(prim.get("material"), int) else None
    uvs = out["TEXCOORD_0"]
    if uvs is not None:
        uvs = texture_transform(doc, material, path).apply(uvs)
        uvs = np.column_stack([uvs[:, 0], 1.0 - uvs[:, 1]])  # back to bottom-left origin
    name = mesh.get("name") if isinstance(mesh.get("name"), str) else f"mesh{mesh_i}"
    return Primitive(positions, faces, out["NORMAL"], uvs, out["TANGENT"], transform, name, material)


def _integer(doc: dict[str, Any], index: int) -> bool:
    return doc["accessors"][index].get("componentType") != 5126


def _unit_xyz(v: np.ndarray) -> np.ndarray:
    """Rows with xyz renormalised (w, if any, kept): what a renderer does with quantized vectors."""
    out = v.copy()
    length = np.linalg.norm(out[:, :3], axis=1)
    ok = length > 0
    out[ok, :3] /= length[ok, None]
    return out


@dataclass(frozen=True)
class UvTransform:
    """KHR_texture_transform in glTF UV space: uv' = offset + R(rotation) (scale * uv)."""

    offset: tuple[float, float] = (0.0, 0.0)
    rotation: float = 0.0
    scale: tuple[float, float] = (1.0, 1.0)

    def apply(self, uv: np.ndarray) -> np.ndarray:
        if self == UvTransform():
            return uv
        su, sv = uv[:, 0] * self.scale[0], uv[:, 1] * self.scale[1]
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        return np.column_stack([self.offset[0] + c * su + s * sv, self.offset[1] - s * su + c * sv])


TEXTURE_INFOS = (("pbrMetallicRoughness", "baseColorTexture"), ("pbrMetallicRoughness", "metallicRoughnessTexture"),
                 (None, "normalTexture"), (None, "occlusionTexture"), (None, "emissiveTexture"))


def texture_transform(doc: dict[str, Any], material: int | None, path: Path) -> UvTransform:
    """The KHR_texture_transform shared by every texture of ``material`` that reads TEXCOORD_0.

    Our quantized glbs put one transform on all of them (gather); a file whose textures use
    different ones has no single UV set to return, so its UVs are read as stored.
    """
    mats = _list(doc, "materials")
    if material is None or not 0 <= material < len(mats) or not isinstance(mats[material], dict):
        return UvTransform()
    found = set()
    for group, slot in TEXTURE_INFOS:
        holder = mats[material].get(group, {}) if group else mats[material]
        info = holder.get(slot) if isinstance(holder, dict) else None
        if not isinstance(info, dict) or info.get("texCoord", 0) != 0:
            continue
        exts = info.get("extensions")
        ext = exts.get("KHR_texture_transform") if isinstance(exts, dict) else None
        try:
            if not isinstance(ext, dict):
                found.add(UvTransform())
                continue
            offset = tuple(float(x) for x in ext.get("offset", (0.0, 0.0)))
            scale = tuple(float(x) for x in ext.get("scale", (1.0, 1.0)))
            rotation = float(ext.get("rotation", 0.0))
            if len(offset) != 2 or len(scale) != 2 or not np.isfinite([*offset, *scale, rotation]).all():
                raise ValueError
            found.add(UvTransform(offset, rotation, scale))
        except (TypeError, ValueError):
            raise InputError(f"material {material}: {slot} has a malformed KHR_texture_transform", path) from None
    return found.pop() if len(found) == 1 else UvTransform()


def _local(node: dict[str, Any], path: Path, what: str) -> np.ndarray:
    """A node's local matrix from ``matrix`` (column-major) or translation / rotation / scale."""
    try:
        if "matrix" in node:
            m = np.array(node["matrix"], np.float64)
            if m.shape != (16,):
                raise ValueError("matrix needs 16 numbers")
            m = m.reshape(4, 4).T
        else:
            t = np.array(node.get("translation", [0, 0, 0]), np.float64).reshape(3)
            x, y, z, w = np.array(node.get("rotation", [0, 0, 0, 1]), np.float64).reshape(4)
            s = np.array(node.get("scale", [1, 1, 1]), np.float64).reshape(3)
            r = np.array([
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ])
            m = np.eye(4)
            m[:3, :3] = r * s
            m[:3, 3] = t
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what}: bad transform ({exc})", path) from None
    if not np.isfinite(m).all():
        raise InputError(f"{what}: transform has NaN or infinite values", path)
    return m


def _roots(doc: dict[str, Any], path: Path) -> list[Any]:
    scenes = _list(doc, "scenes")
    if scenes:
        scene = _item(doc, "scenes", doc.get("scene", 0), path, "the document")
        roots = scene.get("nodes", [])
        return roots if isinstance(roots, list) else []
    nodes = _list(doc, "nodes")
    children = {
        c
        for n in nodes
        if isinstance(n, dict) and isinstance(n.get("children"), list)
        for c in n["children"]
        if isinstance(c, int)
    }
    return [i for i in range(len(nodes)) if i not in children]


def _placements(doc: dict[str, Any], path: Path) -> list[tuple[int, np.ndarray]]:
    """(mesh index, world matrix) of every mesh instance the default scene places."""
    placed: list[tuple[int, np.ndarray]] = []
    if not _list(doc, "nodes") and not _list(doc, "scenes"):
        placed = [(i, np.eye(4)) for i in range(len(_list(doc, "meshes")))]
    else:
        stack = [(r, np.eye(4), ()) for r in reversed(_roots(doc, path))]
        visits = 0
        while stack:
            i, parent, above = stack.pop()
            visits += 1
            if visits > MAX_NODE_VISITS:
                raise InputError(f"the scene places more than {MAX_NODE_VISITS:,} nodes", path)
            node = _item(doc, "nodes", i, path, "a scene")
            if i in above:
                raise InputError(f"node {i} is its own ancestor (a cycle in the node tree)", path)
            world = parent @ _local(node, path, f"node {i}")
            if "mesh" in node:
                placed.append((node["mesh"], world))
            children = node.get("children", [])
            if not isinstance(children, list):
                raise InputError(f"node {i}: children must be a list", path)
            stack.extend((c, world, (*above, i)) for c in reversed(children))
    return placed


def read_primitives(path: str | Path, max_bytes: int | None = None) -> list[Primitive]:
    """Every triangle primitive of the default scene, each with its node's world transform.

    Without scenes, the root nodes are used; without nodes, every mesh once, untransformed.
    """
    path = Path(path)
    doc, bin_chunk = read_document(path, max_bytes)
    buffers = Buffers(doc, bin_chunk, path, max_bytes)
    placed = _placements(doc, path)
    out = []
    for mesh_i, world in placed:
        mesh = _item(doc, "meshes", mesh_i, path, "a node")
        prims = mesh.get("primitives")
        if not isinstance(prims, list):
            raise InputError(f"mesh {mesh_i}: primitives must be a list", path)
        for j in range(len(prims)):
            prim = _primitive(doc, mesh_i, j, buffers, path, world)
            if prim is not None:
                out.append(prim)
    return out


def read_glb(path: str | Path) -> Mesh:
    """Read the one mesh primitive of a .glb/.gltf: positions, normals, tangents, uvs, indices.

    The node's transform is applied when the mesh is placed once (a quantized glb keeps its
    dequantization there); uvs come back with KHR_texture_transform applied and v flipped to
    the bottom-left origin; integer normals and tangents are renormalised.
    """
    path = Path(path)
    doc, bin_chunk = read_document(path)
    meshes = _list(doc, "meshes")
    prims = meshes[0].get("primitives", []) if len(meshes) == 1 and isinstance(meshes[0], dict) else []
    if len(meshes) != 1 or not isinstance(prims, list) or len(prims) != 1:
        raise InputError("read_glb reads files with exactly one mesh of one primitive", path)
    mode = prims[0].get("mode", TRIANGLES) if isinstance(prims[0], dict) else None
    if mode != TRIANGLES:
        raise InputError(f"primitive mode {mode} is not TRIANGLES", path)
    worlds = [w for m, w in _placements(doc, path) if m == 0]
    world = worlds[0] if len(worlds) == 1 else np.eye(4)  # placed once: a quantized glb's dequantization
    prim = _primitive(doc, 0, 0, Buffers(doc, bin_chunk, path), path, world)
    assert prim is not None
    positions, normals, tangents = prim.positions, prim.normals, prim.tangents
    if not np.array_equal(world, np.eye(4)):
        m3 = world[:3, :3]
        positions = positions @ m3.T + world[:3, 3]
        if normals is not None:  # normals by the inverse transpose (the cofactor, up to scale)
            normals = _unit_xyz(normals @ np.linalg.inv(m3))
        if tangents is not None:
            tangents = _unit_xyz(np.column_stack([tangents[:, :3] @ m3.T, tangents[:, 3]]))
    faces = prim.faces if np.linalg.det(world[:3, :3]) >= 0 else prim.faces[:, [0, 2, 1]]  # mirrored
    return Mesh(
        positions=positions,
        indices=faces,
        normals=normals,
        uvs=prim.uvs,
        tangents=tangents,
        name=meshes[0].get("name") or "mesh",
    )


__all__ = ["MAX_JSON_BYTES", "Buffers", "Primitive", "accessor", "read_document", "read_glb",
           "read_primitives", "resolve_uri"]
