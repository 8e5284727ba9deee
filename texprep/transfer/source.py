"""The asset a transfer reads: every primitive of a glTF placed in the scene, merged, with each
material's maps decoded and the per-texture facts a baker needs (texCoord set,
KHR_texture_transform, sampler wrap modes, scale / strength) and its factors.

Unlike texprep.gltf.source_material (which keeps one material's files as they are), a transfer
reads *every* material and samples its pixels, so images are decoded here (bounded first).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from texprep.errors import InputError
from texprep.gltf.read import TEXTURE_INFOS, UvTransform
from texprep.types import Mesh

MAX_IMAGE_PIXELS = 16384 * 16384  # one decoded map (RGBA8: 1 GiB); checked from the header
REPEAT, MIRRORED_REPEAT, CLAMP = 10497, 33648, 33071
WRAP_CODE = {REPEAT: 1, MIRRORED_REPEAT: 2, CLAMP: 0}  # the shader's wrap modes
SLOT_NAMES = {"baseColorTexture": "base", "metallicRoughnessTexture": "mr", "normalTexture": "normal",
              "occlusionTexture": "occlusion", "emissiveTexture": "emissive"}


@dataclass(frozen=True, eq=False)
class Slot:
    """One textureInfo of a material: its decoded image and how the material reads it."""

    pixels: np.ndarray  # (H, W, 4) uint8, row 0 = glTF's v = 0 (the image's top row)
    texcoord: int = 0
    transform: UvTransform = UvTransform()
    wrap: tuple[int, int] = (1, 1)  # WRAP_CODE of wrapS, wrapT
    scale: float = 1.0  # normalTexture.scale / occlusionTexture.strength
    srgb: bool = False


@dataclass(frozen=True, eq=False)
class MaterialRecord:
    """A glTF material's factors, flags and slots (glTF's default material when index is None)."""

    index: int | None
    name: str
    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    metallic: float = 1.0
    roughness: float = 1.0
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)  # emissiveFactor x KHR_materials_emissive_strength
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    slots: dict[str, Slot] = field(default_factory=dict)

    @property
    def key(self) -> tuple:
        """What must agree for two materials to share one (docs/transfer.md, "Material merge")."""
        return (self.alpha_mode, self.alpha_cutoff if self.alpha_mode == "MASK" else None, self.double_sided)


@dataclass(frozen=True, eq=False)
class Source:
    """The scene as one mesh in world space plus, per primitive, its face range and material.

    ``uv0`` / ``uv1`` are the raw TEXCOORD_0 / _1 (glTF's top-left origin, zeros where a
    primitive has none); ``mesh.tangents`` is the frame the normal maps were painted in.
    """

    mesh: Mesh
    uv0: np.ndarray
    uv1: np.ndarray
    parts: list[tuple[int, int, int]]  # (first face, faces, index into materials)
    materials: list[MaterialRecord]
    path: Path


def read_source(path: str | Path) -> Source:
    """Read ``path`` (.glb/.gltf): geometry merged in world space, every material decoded."""
    from texprep.gltf.read import Buffers, _placements, _primitive, accessor, read_document
    from texprep.gltf.source_material import _document

    path = Path(path)
    if path.suffix.lower() not in (".glb", ".gltf"):
        raise InputError("a transfer reads a glTF (.glb or .gltf) with its materials", path)
    doc, bin_chunk = read_document(path)
    buffers = Buffers(doc, bin_chunk, path)
    pieces, parts, mat_of = [], [], {}
    first = 0
    for mesh_i, world in _placements(doc, path):
        prims = doc["meshes"][mesh_i].get("primitives", []) if isinstance(doc.get("meshes"), list) else []
        for j in range(len(prims)):
            prim = _primitive(doc, mesh_i, j, buffers, path, world)
            if prim is None or not len(prim.faces):
                continue
            attrs = prims[j]["attributes"]
            raw = [accessor(doc, attrs[k], buffers, path, f"mesh {mesh_i} primitive {j} {k}") if k in attrs else None
                   for k in ("TEXCOORD_0", "TEXCOORD_1")]
            pieces.append(_placed(prim, raw))
            mat = prim.material
            if mat not in mat_of:
                mat_of[mat] = len(mat_of)
            parts.append((first, len(prim.faces), mat_of[mat]))
            first += len(prim.faces)
    if not pieces:
        raise InputError("the file has no triangles", path)
    doc2, reader = _document(path)
    materials = [_material(doc2, reader, path, m) for m in mat_of]
    return _merge(pieces, parts, materials, path)


def _placed(prim, raw) -> dict[str, Any]:
    """A primitive's arrays moved into world space (normals by the cofactor, winding kept)."""
    from texprep.geometry.io import smooth_normals

    m = prim.transform
    m3 = m[:3, :3]
    det = np.linalg.det(m3)
    pos = prim.positions @ m3.T + m[:3, 3]
    faces = prim.faces if det >= 0 else prim.faces[:, [0, 2, 1]]
    normals = prim.normals @ np.linalg.inv(m3) if prim.normals is not None and abs(det) > 1e-300 else prim.normals
    if normals is None:
        normals = smooth_normals(pos, faces)
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
    tangents = None
    if prim.tangents is not None:
        t = prim.tangents[:, :3] @ m3.T
        t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-30)
        tangents = np.column_stack([t, np.where(prim.tangents[:, 3] < 0, -1.0, 1.0) * (1.0 if det >= 0 else -1.0)])
    n = len(pos)
    uv0, uv1 = (np.zeros((n, 2)) if r is None else r for r in raw)
    return {"positions": pos, "faces": faces, "normals": normals, "tangents": tangents, "uv0": uv0, "uv1": uv1,
            "has_uv0": raw[0] is not None}


def _merge(pieces, parts, materials, path: Path) -> Source:
    offsets = np.cumsum([0] + [len(p["positions"]) for p in pieces])
    cat = {k: np.concatenate([p[k] for p in pieces]) for k in ("positions", "normals", "uv0", "uv1")}
    faces = np.concatenate([p["faces"] + o for p, o in zip(pieces, offsets, strict=False)])
    tangents = None
    if all(p["tangents"] is not None for p in pieces):
        tangents = np.concatenate([p["tangents"] for p in pieces])
    mesh = Mesh(cat["positions"], faces, normals=cat["normals"], uvs=np.column_stack([cat["uv0"][:, 0], 1 - cat["uv0"][:, 1]]),
                tangents=tangents, name=path.stem)
    if tangents is None:
        mesh = _tangents_for_normal_maps(mesh, cat, parts, materials)
        return Source(mesh[0], mesh[1], mesh[2], parts, materials, path)
    return Source(mesh, cat["uv0"], cat["uv1"], parts, materials, path)


def _tangents_for_normal_maps(mesh: Mesh, cat, parts, materials):
    """MikkTSpace on the UVs each primitive's normal map reads (its set, its transform): the
    frame a glTF client builds when the file ships no TANGENT (the spec's rule)."""
    from texprep.geometry.tangents import compute_tangents_with_map

    uv = cat["uv0"].copy()
    face_owner = np.zeros(mesh.n_faces, np.int64)
    for first, count, m in parts:
        face_owner[first:first + count] = m
    vertex_owner = np.zeros(mesh.n_vertices, np.int64)
    vertex_owner[mesh.indices.ravel()] = np.repeat(face_owner, 3)
    for k, mat in enumerate(materials):
        slot = mat.slots.get("normal")
        if slot is None:
            continue
        sel = vertex_owner == k
        src = cat["uv1"] if slot.texcoord == 1 else cat["uv0"]
        uv[sel] = slot.transform.apply(src[sel])
    out, vmap = compute_tangents_with_map(mesh.replace(uvs=np.column_stack([uv[:, 0], 1 - uv[:, 1]])))
    out = out.replace(uvs=mesh.uvs[vmap])
    return out, cat["uv0"][vmap], cat["uv1"][vmap]


def _material(doc: dict[str, Any], reader, path: Path, index: int | None) -> MaterialRecord:
    if index is None:
        return MaterialRecord(None, "default")
    mats = doc.get("materials", [])
    if not isinstance(mats, list) or not 0 <= index < len(mats) or not isinstance(mats[index], dict):
        raise InputError(f"a primitive refers to material {index!r}, the file has {len(mats)}", path)
    mat = mats[index]
    try:
        pbr = mat.get("pbrMetallicRoughness") or {}
        strength = float(((mat.get("extensions") or {}).get("KHR_materials_emissive_strength") or {}).get("emissiveStrength", 1.0))
        slots = {}
        for group, name in TEXTURE_INFOS:
            info = (pbr if group else mat).get(name)
            if isinstance(info, dict) and "index" in info:
                slots[SLOT_NAMES[name]] = _slot(doc, reader, path, info, name)
        return MaterialRecord(
            index, str(mat.get("name") or f"material{index}"),
            tuple(float(c) for c in pbr.get("baseColorFactor", (1, 1, 1, 1))),
            float(pbr.get("metallicFactor", 1.0)), float(pbr.get("roughnessFactor", 1.0)),
            tuple(float(c) * strength for c in mat.get("emissiveFactor", (0, 0, 0))),
            str(mat.get("alphaMode", "OPAQUE")), float(mat.get("alphaCutoff", 0.5)), bool(mat.get("doubleSided", False)),
            slots)
    except (TypeError, ValueError, AttributeError, KeyError) as exc:
        raise InputError(f"material {index} is malformed ({type(exc).__name__}: {exc})", path) from None


def _slot(doc, reader, path: Path, info: dict[str, Any], name: str) -> Slot:
    from texprep.gltf.source_material import _image

    texcoord = int(info.get("texCoord", 0))
    if texcoord not in (0, 1):
        raise InputError(f"{name} reads TEXCOORD_{texcoord}; a transfer reads sets 0 and 1", path)
    ext = (info.get("extensions") or {}).get("KHR_texture_transform")
    transform = UvTransform()
    if isinstance(ext, dict):
        texcoord = int(ext.get("texCoord", texcoord))
        transform = UvTransform(tuple(float(x) for x in ext.get("offset", (0, 0))), float(ext.get("rotation", 0.0)),
                                tuple(float(x) for x in ext.get("scale", (1, 1))))
    tex = doc["textures"][info["index"]]
    sampler = doc.get("samplers", [])[tex["sampler"]] if isinstance(tex.get("sampler"), int) else {}
    wrap = tuple(WRAP_CODE.get(int(sampler.get(k, REPEAT)), 1) for k in ("wrapS", "wrapT"))
    if "source" not in tex:
        raise InputError(f"{name}: texture {info['index']} has no PNG/JPEG source texprep can decode", path)
    data, where, _ = _image(doc, info, reader, path)
    scale = float(info.get("scale", info.get("strength", 1.0)))
    return Slot(decode(data, where, path), texcoord, transform, wrap, scale, name in ("baseColorTexture", "emissiveTexture"))


def decode(data: bytes, where: str, path: Path) -> np.ndarray:
    """(H, W, 4) uint8 of an encoded image, its size bounded before the pixels are decoded."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as img:
            if img.width * img.height > MAX_IMAGE_PIXELS:
                raise InputError(f"image {where} is {img.width}x{img.height}, over the {MAX_IMAGE_PIXELS:,}-pixel bound", path)
            if img.mode in ("I;16", "I;16B", "I"):
                px = (np.asarray(img, np.uint32) >> 8).astype(np.uint8)
                img = Image.fromarray(px)
            return np.asarray(img.convert("RGBA"))
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"image {where} cannot be decoded ({exc})", path) from None
