"""Gather: turn an Asset into a GltfModel (JSON objects + blobs), no byte layout here.

Mirrors glTF-Blender-IO's split: this module decides *what* goes in the file (accessors,
material, images); encode.py decides *where* the bytes go.
"""

from __future__ import annotations

import hashlib
import io
from typing import Any

import numpy as np

from texprep.errors import InputError
from texprep.gltf.model import (
    ARRAY_BUFFER,
    ELEMENT_ARRAY_BUFFER,
    LINEAR,
    LINEAR_MIPMAP_LINEAR,
    REPEAT,
    TRIANGLES,
    UNSIGNED_SHORT,
    Blob,
    GltfModel,
)
from texprep.images import jpeg_sof
from texprep.types import Asset, MaterialPack, Mesh, TextureMap

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
JPEG_MAGIC = b"\xff\xd8\xff"
WEBP_EXT = "EXT_texture_webp"  # a RIFF/WEBP image is embedded through this extension
MAX_IMAGE_BYTES = 2**31  # GLB lengths are uint32: one image over 2 GiB cannot share a file
RESTART_U16 = 65535  # primitive restart value for uint16 indices: never a real index
# colour-space chunks: glTF says clients MUST ignore them, the validator warns on them
PNG_COLOUR_CHUNKS = {b"iCCP", b"gAMA", b"cHRM", b"sRGB", b"cICP"}
# Pillow modes a PNG can hold as they are; anything else is converted or refused
PNG_MODES = {"1", "L", "LA", "P", "RGB", "RGBA", "I;16"}
# (SOF marker, precision, components) every glTF viewer decodes: 8-bit Huffman baseline,
# extended or progressive, grey or YCbCr; others (CMYK/YCCK, 12-bit, lossless, arithmetic)
# are converted to PNG, or refused when Pillow cannot decode them
WEB_JPEG = {(sof, 8, n) for sof in (0xC0, 0xC1, 0xC2) for n in (1, 3)}


def gather(asset: Asset, quantize: bool = False) -> GltfModel:
    """Build the glTF model of ``asset``: one scene, one node, one mesh, one primitive.

    ``quantize``: KHR_mesh_quantization (texprep/gltf/quantize.py); the errors it adds are
    recorded in ``model.stats["quantization"]``.
    """
    from texprep import __version__

    mesh = asset.mesh
    model = GltfModel(doc={"asset": {"version": "2.0", "generator": f"texprep {__version__}"}})
    node: dict[str, Any] = {"mesh": 0, "name": mesh.name}
    primitive = _gather_primitive(model, mesh, node if quantize else None)
    if asset.material is not None:
        primitive["material"] = _gather_material(model, asset.material, mesh.uvs is not None)
        _baked_occlusion(model, model.doc["materials"][primitive["material"]], asset)
    if quantize and mesh.uvs is not None:
        material = model.doc["materials"][primitive["material"]] if "material" in primitive else {}
        _quantize_uvs(model, primitive, material, asset)
    model.doc["meshes"] = [{"name": mesh.name, "primitives": [primitive]}]
    model.doc["nodes"] = [node]
    model.doc["scenes"] = [{"nodes": [0]}]
    model.doc["scene"] = 0
    return model


def _require(model: GltfModel, extension: str) -> None:
    for key in ("extensionsUsed", "extensionsRequired"):
        if extension not in model.doc.setdefault(key, []):
            model.doc[key].append(extension)


def _gather_primitive(model: GltfModel, mesh: Mesh, node: dict[str, Any] | None = None) -> dict[str, Any]:
    """The primitive's accessors; with ``node`` (quantize) positions, normals and tangents are
    integers and the node gets the positions' translation and scale."""
    if mesh.n_vertices == 0 or mesh.n_faces == 0:
        raise InputError(
            f"mesh {mesh.name!r} is empty ({mesh.n_vertices} vertices, {mesh.n_faces} faces)"
        )
    with np.errstate(over="ignore"):  # overflow becomes inf, refused just below
        positions = mesh.positions.astype("<f4")
    if not np.isfinite(positions).all():
        raise InputError(f"mesh {mesh.name!r} has non-finite (or float32-overflowing) positions")
    if node is None:
        attrs = {"POSITION": model.add_accessor(positions, "VEC3", ARRAY_BUFFER, minmax=True)}
    else:
        from texprep.gltf import quantize as qz

        _require(model, "KHR_mesh_quantization")
        qp = qz.positions(positions)
        node["translation"] = list(qp.translation)
        node["scale"] = [qp.step] * 3
        attrs = {"POSITION": model.add_accessor(qp.data, "VEC3", ARRAY_BUFFER, minmax=True)}
        model.stats["quantization"] = {"position_max": qp.max_error, "model_size": qp.extent,
                                       "position_fraction": qp.max_error / qp.extent if qp.extent else 0.0,
                                       "position_step": qp.step}
    if mesh.normals is not None:
        normals = unit_float32(mesh.normals, fallback=(0.0, 0.0, 1.0))
        if node is None:
            attrs["NORMAL"] = model.add_accessor(normals, "VEC3", ARRAY_BUFFER)
        else:
            data, angle = qz.unit_bytes(normals, pad=True)
            attrs["NORMAL"] = model.add_accessor(data, "VEC3", ARRAY_BUFFER, normalized=True)
            model.stats["quantization"]["normal_max_deg"] = angle
    if mesh.tangents is not None:
        tangents = _tangents(mesh.tangents)
        if node is None:
            attrs["TANGENT"] = model.add_accessor(tangents, "VEC4", ARRAY_BUFFER)
        else:
            data, angle = qz.tangent_bytes(tangents)
            attrs["TANGENT"] = model.add_accessor(data, "VEC4", ARRAY_BUFFER, normalized=True)
            model.stats["quantization"]["tangent_max_deg"] = angle
    for i, uvs in enumerate(mesh.uv_sets):  # TEXCOORD_0 = uvs, TEXCOORD_1 = uvs1
        attrs[f"TEXCOORD_{i}"] = model.add_accessor(gltf_uvs(uvs), "VEC2", ARRAY_BUFFER)
    index_type = "<u2" if int(mesh.indices.max()) < RESTART_U16 else "<u4"
    indices = mesh.indices.astype(index_type).reshape(-1)
    return {
        "attributes": attrs,
        "indices": model.add_accessor(indices, "SCALAR", ELEMENT_ARRAY_BUFFER),
        "mode": TRIANGLES,
    }


def gltf_uvs(uvs: np.ndarray) -> np.ndarray:
    """float32 UVs with glTF's top-left origin: (u, 1 - v), the flip computed in float64."""
    uv = np.empty((len(uvs), 2), "<f4")
    uv[:, 0] = uvs[:, 0]
    uv[:, 1] = 1.0 - uvs[:, 1]
    return uv


def _texels(asset: Asset) -> tuple[int, int]:
    """(width, height) of the largest texture the glb embeds (the pack's displacement is not)."""
    pack = asset.material
    maps = [m for r, m in pack.maps.items() if r not in ("displacement", "height")] if pack is not None else []
    return (max((m.width for m in maps), default=0), max((m.height for m in maps), default=0))


def _uv_infos(material: dict[str, Any]) -> list[dict[str, Any]]:
    """The material's textureInfos that read TEXCOORD_0."""
    infos = [material.get("pbrMetallicRoughness", {}).get(s) for s in TEXTURE_SLOTS]
    infos += [material.get(s) for s in MATERIAL_SLOTS]
    return [i for i in infos if isinstance(i, dict) and i.get("texCoord", 0) == 0]


def _quantize_uvs(model: GltfModel, primitive: dict[str, Any], material: dict[str, Any], asset: Asset) -> None:
    """TEXCOORD_0 as normalized UNSIGNED_SHORT, if textures read it (their KHR_texture_transform
    carries the UV box) and the error stays within UV_BOUND_TEXELS; else it stays float."""
    from texprep.gltf import quantize as qz

    infos, (width, height) = _uv_infos(material), _texels(asset)
    stats = model.stats["quantization"]
    if not infos or not width:
        stats["texcoord"] = "float (no texture to carry KHR_texture_transform)"
        return
    acc = model.doc["accessors"][primitive["attributes"]["TEXCOORD_0"]]
    qt = qz.texcoords(model.blobs[acc["bufferView"]].data)
    texels = max(qt.max_error[0] * width, qt.max_error[1] * height)
    stats.update(uv_max_texels=texels, texture_size=[width, height])
    if texels > qz.UV_BOUND_TEXELS:
        stats["texcoord"] = f"float (UNSIGNED_SHORT would miss by {texels:.2f} texels)"
        return
    model.blobs[acc["bufferView"]] = Blob(qt.data, ARRAY_BUFFER)
    acc.update(componentType=UNSIGNED_SHORT, normalized=True)
    stats["texcoord"] = "unsigned short"
    for info in infos:
        info.setdefault("extensions", {})["KHR_texture_transform"] = {"offset": list(qt.offset),
                                                                    "scale": list(qt.scale)}
    _require(model, "KHR_texture_transform")


TEXTURE_SLOTS = ("baseColorTexture", "metallicRoughnessTexture")  # inside pbrMetallicRoughness
MATERIAL_SLOTS = ("normalTexture", "occlusionTexture", "emissiveTexture")


def unit_float32(vectors: np.ndarray, fallback: tuple[float, ...]) -> np.ndarray:
    """Cast to float32, then normalise in float32 so the *written* values are unit length.

    Zero or non-finite vectors (degenerate faces, unreferenced vertices) become ``fallback``,
    since the validator rejects any non-unit normal.
    """
    v = vectors.astype("<f4")
    length = np.sqrt(np.einsum("ij,ij->i", v, v))
    bad = ~(np.isfinite(length) & (length > 1e-20))
    length[bad] = 1.0
    v /= length[:, None]
    if bad.any():
        v[bad] = fallback
    return v


def _tangents(tangents: np.ndarray) -> np.ndarray:
    out = np.empty((len(tangents), 4), "<f4")
    out[:, :3] = unit_float32(tangents[:, :3], fallback=(1.0, 0.0, 0.0))
    out[:, 3] = np.where(tangents[:, 3] < 0, -1.0, 1.0)  # handedness: exactly +-1
    return out


def _gather_material(model: GltfModel, pack: MaterialPack, has_uvs: bool) -> int:
    if "gltf_material" in pack.manifest:  # a source glTF's own material (gltf/source_material.py)
        from texprep.gltf.source_material import gather_material

        return gather_material(model, pack)
    albedo, arm, normal = (pack.get(r) if has_uvs else None for r in ("albedo", "arm", "normal"))
    colour = pack.manifest.get("defaults", {}).get("albedo") if albedo is None else None
    # no albedo map: the manifest's default colour (ingest records it) as the factor
    factor = [float(c) for c in colour][:4] if isinstance(colour, (list, tuple)) and len(colour) == 4 else [1.0] * 4
    pbr: dict[str, Any] = {"baseColorFactor": factor}
    material: dict[str, Any] = {"name": pack.name, "pbrMetallicRoughness": pbr}
    if albedo is not None:
        pbr["baseColorTexture"] = {"index": _texture(model, albedo), "texCoord": 0}
    if arm is not None:
        # one texture read twice: R = occlusion, G = roughness, B = metalness (glTF's packing)
        arm_tex = _texture(model, arm)
        pbr["metallicRoughnessTexture"] = {"index": arm_tex, "texCoord": 0}
        material["occlusionTexture"] = {"index": arm_tex, "texCoord": 0, "strength": 1.0}
        pbr["metallicFactor"] = 1.0
        pbr["roughnessFactor"] = 1.0
    else:
        # no ARM map: a rough dielectric rather than glTF's default (fully metallic)
        pbr["metallicFactor"] = 0.0
        pbr["roughnessFactor"] = 1.0
    if normal is not None:
        if normal.normal_convention not in (None, "gl"):
            raise InputError(
                f"normal map is in the {normal.normal_convention!r} convention; glTF needs 'gl' "
                "(ingest converts it)",
                normal.path,
            )
        material["normalTexture"] = {"index": _texture(model, normal), "texCoord": 0, "scale": 1.0}
    return model.append("materials", material)


def _baked_occlusion(model: GltfModel, material: dict[str, Any], asset: Asset) -> None:
    """A geometry AO map baked on UV set 1 (stage bake.ao) as the occlusion, ``texCoord = 1``:
    it replaces the pack's tiling AO (glTF has one occlusion slot; docs/bake.md)."""
    from texprep.transfer.ao import AO_ROLE

    tmap = asset.material.get(AO_ROLE)
    if tmap is not None and asset.mesh.uvs1 is not None:
        material["occlusionTexture"] = {"index": _texture(model, tmap), "texCoord": 1, "strength": 1.0}


def _texture(model: GltfModel, tmap: TextureMap) -> int:
    """Embed ``tmap``'s image once (deduplicated by bytes) and return its texture index."""
    data, mime = image_bytes(tmap)
    if not model.doc.get("samplers"):
        model.doc["samplers"] = [
            {
                "magFilter": LINEAR,
                "minFilter": LINEAR_MIPMAP_LINEAR,
                "wrapS": REPEAT,
                "wrapT": REPEAT,
            }
        ]
    for i, image in enumerate(model.doc.get("images", [])):
        if model.blobs[image["bufferView"]].data == data:
            return next(t for t, tex in enumerate(model.doc["textures"])
                        if tex.get("source", tex.get("extensions", {}).get(WEBP_EXT, {}).get("source")) == i)
    name = tmap.path.stem if tmap.path is not None else tmap.role
    image = model.append(
        "images", {"bufferView": model.add_blob(data), "mimeType": mime, "name": name}
    )
    if mime == "image/webp":  # EXT_texture_webp has no core fallback here: required
        for key in ("extensionsUsed", "extensionsRequired"):
            if WEBP_EXT not in model.doc.setdefault(key, []):
                model.doc[key].append(WEBP_EXT)
        return model.append("textures", {"sampler": 0, "extensions": {WEBP_EXT: {"source": image}}})
    return model.append("textures", {"sampler": 0, "source": image})


def image_bytes(tmap: TextureMap) -> tuple[bytes, str]:
    """File bytes of a PNG/JPEG map as they are; other formats (or pixels) re-encoded as PNG.

    The bytes are read once and, when the map records a sha256 (an ingested pack), hashed as
    read: a file swapped or edited after ingest is refused, never embedded.
    """
    if tmap.path is not None:
        try:
            if (size := tmap.path.stat().st_size) > MAX_IMAGE_BYTES:
                raise InputError(f"{tmap.role} map is {size} bytes; a GLB holds at most 4 GiB in all", tmap.path)
            raw = tmap.path.read_bytes()
        except OSError as exc:
            raise InputError(f"cannot read {tmap.role} map: {exc.strerror or exc}", tmap.path) from exc
        if tmap.sha256 is not None and (got := hashlib.sha256(raw).hexdigest()) != tmap.sha256:
            raise InputError(
                f"{tmap.role} map changed since it was ingested (sha256 {got[:12]}..., expected "
                f"{tmap.sha256[:12]}...); re-run texprep ingest",
                tmap.path,
            )
        if raw.startswith(PNG_MAGIC):
            return strip_png_colour(raw, tmap), "image/png"
        if raw[:4] == b"RIFF" and raw[8:12] == b"WEBP":
            return raw, "image/webp"
        if raw.startswith(JPEG_MAGIC):
            if jpeg_frame(raw) not in WEB_JPEG:  # CMYK/YCCK, 12-bit, lossless, arithmetic
                return _to_png(tmap, raw), "image/png"
            return strip_jpeg_icc(raw, tmap), "image/jpeg"
        return _to_png(tmap, raw), "image/png"
    if tmap.pixels is not None:
        return _to_png(tmap, None), "image/png"
    raise InputError(f"{tmap.role} map has neither a file nor pixels")


def _to_png(tmap: TextureMap, raw: bytes | None) -> bytes:
    from PIL import Image

    try:
        img = Image.open(io.BytesIO(raw)) if raw is not None else Image.fromarray(tmap.pixels)
        img.load()
    except Exception as exc:  # Pillow raises many types for unreadable data
        raise InputError(
            f"{tmap.role} map is not a PNG or web JPEG and Pillow cannot convert it ({exc})",
            tmap.path,
        ) from exc
    if img.mode in ("CMYK", "YCbCr", "LAB", "HSV"):
        img = img.convert("RGB")
    if img.mode not in PNG_MODES:
        raise InputError(
            f"{tmap.role} map has pixel mode {img.mode} (float or 32-bit); glTF embeds only "
            "8/16-bit PNG or JPEG: convert it to PNG first",
            tmap.path,
        )
    out = io.BytesIO()
    img.save(out, format="PNG")  # Pillow writes no timestamp chunk: output is deterministic
    return out.getvalue()


def strip_png_colour(raw: bytes, tmap: TextureMap) -> bytes:
    """Drop colour-space chunks from a PNG; every other chunk (pixels included) stays as is."""
    out, pos = [PNG_MAGIC], len(PNG_MAGIC)
    while pos < len(raw):
        if pos + 12 > len(raw):
            raise InputError(f"{tmap.role} map is a truncated PNG", tmap.path)
        length = int.from_bytes(raw[pos : pos + 4], "big")
        end = pos + 12 + length
        if raw[pos + 4 : pos + 8] not in PNG_COLOUR_CHUNKS:
            out.append(raw[pos:end])
        pos = end
    return b"".join(out)


def jpeg_frame(raw: bytes) -> tuple[int, int, int] | None:
    """(SOF marker, sample precision, components) from a JPEG's frame header; None if absent."""
    pos = jpeg_sof(raw)
    return None if pos is None else (raw[pos + 1], raw[pos + 4], raw[pos + 9])


def strip_jpeg_icc(raw: bytes, tmap: TextureMap) -> bytes:
    """Drop APP2 ICC_PROFILE segments from a JPEG's header; the scan data is untouched."""
    out, pos = [raw[:2]], 2
    while pos + 4 <= len(raw) and raw[pos] == 0xFF:
        marker = raw[pos + 1]
        if marker == 0xDA:  # start of scan: the rest is entropy-coded data
            break
        end = pos + 2 + int.from_bytes(raw[pos + 2 : pos + 4], "big")
        if not (marker == 0xE2 and raw[pos + 4 : pos + 16] == b"ICC_PROFILE\0"):
            out.append(raw[pos:end])
        pos = end
    if pos + 2 > len(raw) or raw[pos] != 0xFF:
        raise InputError(f"{tmap.role} map is a malformed JPEG", tmap.path)
    out.append(raw[pos:])
    return b"".join(out)
