"""A source glTF's own material, kept through `unwrap` (rules in docs/unwrap.md, "Materials").

``read_source_material`` reads the one material a .gltf/.glb's primitives use (factors and
baseColor / metallicRoughness / normal / occlusion / emissive textures), copies its images into
a work folder and returns a MaterialPack; ``gather_material`` is the gather side: it writes that
material back with the factors and texture slots the source had.
"""

from __future__ import annotations

import base64
import functools
import json
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from texprep.errors import InputError
from texprep.types import MaterialPack, TextureMap
from texprep.web.decode import readable_image, texture_source

# glTF texture slot -> (MaterialPack role, colour space)
SLOTS = {
    "baseColorTexture": ("albedo", "srgb"),
    "metallicRoughnessTexture": ("metallic_roughness", "linear"),
    "normalTexture": ("normal", "linear"),
    "occlusionTexture": ("occlusion", "linear"),
    "emissiveTexture": ("emissive", "srgb"),
}
# material fields copied as they are (the validator checks their ranges on output)
PLAIN = ("alphaMode", "alphaCutoff", "doubleSided", "emissiveFactor")
PBR_PLAIN = ("baseColorFactor", "metallicFactor", "roughnessFactor")
MANIFEST_KEY = "gltf_material"


@dataclass(frozen=True)
class SourceMaterial:
    """What the model file's material allows: ``pack`` to keep (or None) and why not (``note``)."""

    pack: MaterialPack | None
    textured: bool
    note: str | None = None


def read_source_material(model: str | Path, workdir: str | Path, *, own_uvs: bool) -> SourceMaterial | None:
    """The material of ``model`` (.gltf/.glb) as a MaterialPack whose maps live in ``workdir``.

    None when the file has no material (or is not glTF). ``own_uvs`` False (a projection makes
    new UVs): a textured material is dropped with a note, a factor-only one is kept. Images
    must be embedded or resolve inside the glTF's folder (else InputError, exit 2).
    """
    model = Path(model)
    if model.suffix.lower() not in (".gltf", ".glb"):
        return None
    doc, bin_chunk = _document(model)
    try:
        return _read(model, doc, bin_chunk, Path(workdir), own_uvs)
    except (AttributeError, TypeError, KeyError, ValueError) as exc:  # malformed material JSON
        raise InputError(f"cannot read the file's material ({type(exc).__name__}: {exc})", model) from None


def _read(model: Path, doc: dict[str, Any], bin_chunk, workdir: Path, own_uvs: bool) -> SourceMaterial | None:
    # None (glTF's default material) counts as a material of its own when mixed with others
    used = {p.get("material") for m in doc.get("meshes", []) for p in m.get("primitives", [])}
    materials = doc.get("materials", [])
    if used <= {None}:
        return None
    if len(used) > 1:
        note = f"material of {model.name} dropped: its primitives use {len(used)} materials and the .glb has one"
        return SourceMaterial(None, True, note)
    index = next(iter(used))
    if not isinstance(index, int) or not 0 <= index < len(materials):
        raise InputError(f"primitive refers to material {index!r}, the file has {len(materials)}", model)
    mat = materials[index]
    slots = _slots(mat)
    if slots and not own_uvs:
        note = f"material of {model.name} dropped: its textures need the file's own UVs; use --method as-is to keep it"
        return SourceMaterial(None, True, note)
    # one KHR_texture_transform shared by every slot is applied to the UVs by the reader (gltf/read.py)
    moves = {json.dumps((info.get("extensions") or {}).get("KHR_texture_transform"), sort_keys=True)
             for slot, info in slots.items() if not _baked_ao(slot, info)}
    bad = [s for s, info in slots.items() if (info.get("texCoord", 0) != 0 and not _baked_ao(s, info))
           or (len(moves) > 1 and "KHR_texture_transform" in (info.get("extensions") or {}))]
    if bad:
        note = f"material of {model.name} dropped: {', '.join(bad)} reads a second UV set or a texture transform"
        return SourceMaterial(None, True, note)
    textures = doc.get("textures", [])
    plain = [s for s, info in slots.items() if isinstance(info["index"], int) and 0 <= info["index"] < len(textures)
             and texture_source(textures[info["index"]]) is not None]
    if len(plain) < len(slots):  # e.g. KHR_texture_basisu only
        note = f"material of {model.name} dropped: a texture has no PNG/JPEG source texprep can embed"
        return SourceMaterial(None, True, note)
    out = workdir / "source-material"
    out.mkdir(parents=True, exist_ok=True)
    maps: dict[str, TextureMap] = {}
    for slot, info in slots.items():
        role, colorspace = SLOTS[slot]
        if _baked_ao(slot, info):  # read on TEXCOORD_1 (stage bake.ao): its own role
            from texprep.transfer.ao import AO_ROLE

            role = AO_ROLE
        data, where, stem = _image(doc, info, bin_chunk, model)
        data = readable_image(data, where, model)  # AVIF -> PNG: the renderer's OpenImageIO has no AVIF
        (out / role).mkdir(exist_ok=True)  # one folder per role: two images may share a name
        maps[role] = _texture_map(role, colorspace, data, out / role / f"{stem}{_suffix(data)}", where, model)
    name = mat.get("name") or model.stem
    first = next(iter(maps.values()), None)
    resolution = (first.width, first.height) if first is not None else (0, 0)
    manifest = {MANIFEST_KEY: _fields(mat, slots), "source": str(model)}
    return SourceMaterial(MaterialPack(name, maps, resolution, None, manifest, out), bool(slots))


def _baked_ao(slot: str, info: dict[str, Any]) -> bool:
    """An occlusion map on TEXCOORD_1 without a transform: a bake atlas (stage bake.ao) kept apart."""
    return slot == "occlusionTexture" and info.get("texCoord", 0) == 1 and "KHR_texture_transform" not in (
        info.get("extensions") or {})


def _slots(mat: dict[str, Any]) -> dict[str, dict[str, Any]]:
    pbr = mat.get("pbrMetallicRoughness") or {}
    out = {}
    for slot in SLOTS:
        info = pbr.get(slot) if slot in ("baseColorTexture", "metallicRoughnessTexture") else mat.get(slot)
        if isinstance(info, dict) and "index" in info:
            out[slot] = info
    return out


def _fields(mat: dict[str, Any], slots: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The factors and flags to write back, plus each slot's scale or strength."""
    pbr = mat.get("pbrMetallicRoughness") or {}
    fields = {k: mat[k] for k in PLAIN if k in mat}
    fields["pbr"] = {k: pbr[k] for k in PBR_PLAIN if k in pbr}
    fields["slots"] = {s: {k: v for k, v in info.items() if k in ("scale", "strength")} for s, info in slots.items()}
    return fields


def _document(model: Path) -> tuple[dict[str, Any], Callable[[], bytes | None]]:
    """The JSON document and a reader of the GLB BIN chunk (read only if an image needs it)."""
    try:
        with open(model, "rb") as fh:
            head = fh.read(20)
            if head[:4] != b"glTF":
                text, where = head + fh.read(), None
            else:
                size, kind = struct.unpack_from("<II", head, 12) if len(head) == 20 else (0, 0)
                text = fh.read(size) if kind == 0x4E4F534A else b""
                where = 20 + size
    except OSError as exc:
        raise InputError(f"cannot read glTF: {exc.strerror}", model) from exc

    @functools.cache  # several images may share the one BIN chunk: read it once
    def bin_chunk() -> bytes | None:
        if where is None:
            return None
        with open(model, "rb") as fh:
            fh.seek(where)
            head = fh.read(8)
            if len(head) < 8 or struct.unpack_from("<I", head, 4)[0] != 0x004E4942:
                return None
            return fh.read(struct.unpack_from("<I", head)[0])

    try:
        return json.loads(text.decode("utf-8")), bin_chunk
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not a glTF file (bad JSON: {exc})", model) from exc


def _image(doc: dict[str, Any], info: dict[str, Any], bin_chunk: Callable[[], bytes | None], model: Path) -> tuple[bytes, str, str]:
    """The encoded bytes of the image behind texture ``info["index"]``, where they came from and
    a safe file stem (the image's name)."""
    try:
        texture = doc["textures"][info["index"]]
        image = doc["images"][texture_source(texture)]
    except (KeyError, IndexError, TypeError):
        raise InputError(f"material texture {info.get('index')!r} has no image texprep can read", model) from None
    uri = image.get("uri")
    stem = _stem(image.get("name") or (Path(unquote(uri)).stem if uri and not uri.startswith("data:") else ""))
    if uri is None:
        try:
            view = doc["bufferViews"][image["bufferView"]]
            buf = doc["buffers"][view["buffer"]]
        except (KeyError, IndexError, TypeError):
            raise InputError("material image has neither a uri nor a valid bufferView", model) from None
        data = _buffer(buf, bin_chunk, model)
        start = view.get("byteOffset", 0)
        chunk = data[start : start + view["byteLength"]]
        if len(chunk) != view["byteLength"]:
            raise InputError("material image's bufferView runs past its buffer", model)
        return chunk, f"{model.name} (embedded image {texture_source(texture)})", stem
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1]), f"{model.name} (data uri)", stem
    return _inside(model, uri), uri, stem


def _stem(name: str) -> str:
    """A file stem made of the name's safe characters (the name may hold slashes or dots)."""
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in name).strip("_")
    return safe[:80] or "image"


def _buffer(buf: dict[str, Any], bin_chunk: Callable[[], bytes | None], model: Path) -> bytes:
    uri = buf.get("uri")
    if uri is None:
        data = bin_chunk()
        if data is None:
            raise InputError("material image sits in a buffer without a GLB BIN chunk", model)
        return data
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    return _inside(model, uri)


def _inside(model: Path, uri: str) -> bytes:
    """The bytes of the file ``uri`` names, which must exist inside the glTF's own folder."""
    root = model.parent.resolve()
    path = (root / unquote(uri)).resolve()
    if "://" in uri or not path.is_relative_to(root):
        raise InputError(f"material image {uri!r} points outside the glTF's folder", model)
    if not path.is_file():
        raise InputError(f"material image {uri!r} is missing", model)
    try:
        return path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read material image {uri!r}: {exc.strerror}", model) from exc


def _suffix(data: bytes) -> str:
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return ".webp"
    return ".png" if data[:8] == b"\x89PNG\r\n\x1a\n" else ".jpg" if data[:3] == b"\xff\xd8\xff" else ".img"


def _texture_map(role: str, colorspace: str, data: bytes, path: Path, where: str, model: Path) -> TextureMap:
    from PIL import Image

    from texprep.images import open_encoded

    with open_encoded(data, model, f"material image {where}") as img:  # the pixel budget, on the header
        width, height, mode = img.width, img.height, img.mode
    try:
        path.write_bytes(data)
    except OSError as exc:  # full disk or unwritable temp folder: an environment fault, exit 2
        raise InputError(f"cannot copy material image {where} to {path.parent}: {exc.strerror}", model) from exc
    depth = 16 if mode.startswith("I;16") else 8
    channels = Image.getmodebands(mode) if mode in Image.MODES else 1
    convention = "gl" if role == "normal" else None  # glTF normal maps are OpenGL-style by spec
    return TextureMap(role, path, width, height, channels, depth, colorspace, source=where, normal_convention=convention)


def gather_material(model: Any, pack: MaterialPack) -> int:
    """Append ``pack`` (from read_source_material) to the GltfModel with its source's fields."""
    from texprep.gltf.gather import _texture

    fields = pack.manifest[MANIFEST_KEY]
    material: dict[str, Any] = {"name": pack.name}
    material.update({k: fields[k] for k in PLAIN if k in fields})
    pbr: dict[str, Any] = dict(fields.get("pbr", {}))
    for slot, extra in fields.get("slots", {}).items():
        tmap = pack.get(SLOTS[slot][0])
        if tmap is None:
            continue
        info = {"index": _texture(model, tmap), "texCoord": 0, **extra}
        if slot in ("baseColorTexture", "metallicRoughnessTexture"):
            pbr[slot] = info
        else:
            material[slot] = info
    material["pbrMetallicRoughness"] = pbr
    return model.append("materials", material)
