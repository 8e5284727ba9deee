"""Material merge: the source's materials become one per compatibility group, all reading one
atlas whose texels already hold every factor (baseColorFactor, metallic / roughness factors,
occlusion strength, normal scale, emissiveFactor x emissive strength).

Materials are compatible when they agree on alphaMode (and alphaCutoff for MASK) and
doubleSided: those are per-draw states no texel can hold. Each group is one primitive and one
material; the groups share the atlas textures (the glb embeds each image once).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texprep.color import srgb_encode
from texprep.transfer.raster import Maps
from texprep.transfer.source import MaterialRecord, Source
from texprep.types import MaterialPack, TextureMap

MANIFEST_KEY = "gltf_material"  # texprep.gltf.source_material's: gather writes these fields back


@dataclass(frozen=True)
class Group:
    """One output material: the source materials it merges and the faces it draws."""

    key: tuple
    materials: tuple[int, ...]
    faces: np.ndarray  # bool per face of the merged mesh


def groups(src: Source) -> list[Group]:
    """The compatibility groups in the order their first material appears."""
    n_faces = src.mesh.n_faces
    by_key: dict[tuple, list[int]] = {}
    for _, _, m in src.parts:
        ms = by_key.setdefault(src.materials[m].key, [])
        if m not in ms:
            ms.append(m)
    out = []
    for key, ms in by_key.items():
        faces = np.zeros(n_faces, bool)
        for first, count, m in src.parts:
            if m in ms:
                faces[first:first + count] = True
        out.append(Group(key, tuple(ms), faces))
    return out


def describe(src: Source, gs: list[Group]) -> str | None:
    """One line naming the materials kept apart, None when everything merged into one."""
    if len(gs) < 2:
        return None

    def name(g: Group) -> str:
        mode, cutoff, two = g.key
        what = f"{mode}{f' cutoff {cutoff:g}' if cutoff is not None else ''}{', double-sided' if two else ''}"
        return f"{', '.join(src.materials[m].name for m in g.materials)} ({what})"

    return f"{len(gs)} materials kept apart (alpha mode / double-sidedness differ; one atlas shared): " + "; ".join(
        name(g) for g in gs)


def to_u8(x: np.ndarray) -> np.ndarray:
    return (np.clip(x, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


PNG_LEVEL = 3  # zlib level of the atlas PNGs: level 6 (Pillow's default) took 2.5x as long for 3% less


def _tmap(role: str, px: np.ndarray, colorspace: str, workdir: Path) -> TextureMap:
    """``px`` encoded as a PNG in ``workdir`` (gather embeds the file's bytes as they are)."""
    from PIL import Image

    path = workdir / f"{role}.png"
    Image.fromarray(np.ascontiguousarray(px)).save(path, format="PNG", compress_level=PNG_LEVEL)
    return TextureMap(role, path, px.shape[1], px.shape[0], px.shape[2], 8, colorspace,
                      source="texprep transfer", normal_convention="gl" if role == "normal" else None)


@dataclass(frozen=True)
class Images:
    """The encoded 8-bit atlas images (None: not written) and the emissive factor."""

    base: np.ndarray
    orm: np.ndarray | None
    normal: np.ndarray | None
    emissive: np.ndarray | None
    emissive_factor: tuple[float, float, float]
    occlusion: bool


def encode(src: Source, maps: Maps, ao: np.ndarray | None = None) -> Images:
    """The atlas maps as 8-bit images: base colour sRGB (+ alpha when any material blends or
    masks), ORM linear, normal as (n + 1) / 2, emission sRGB (factor 1)."""
    mats = src.materials
    alpha = any(m.alpha_mode != "OPAQUE" for m in mats)
    base = np.concatenate([srgb_encode(maps.base[..., :3]), maps.base[..., 3:4]], -1) if alpha else srgb_encode(maps.base[..., :3])
    has_occ = any("occlusion" in m.slots for m in mats) or ao is not None
    orm = None
    if has_occ or any("mr" in m.slots for m in mats) or len({(m.metallic, m.roughness) for m in mats}) > 1:
        orm = maps.orm[..., :3].copy()
        if ao is not None:  # the file's own AO (baked from this model) and the geometry's: the darker
            orm[..., 0] = np.minimum(orm[..., 0], ao)  # (a product would count the same shadow twice)
    normal = (maps.normal[..., :3] * 0.5 + 0.5) if any("normal" in m.slots for m in mats) else None
    emissive, factor = None, (0.0, 0.0, 0.0)
    if any(any(m.emissive) for m in mats):  # glTF caps emissiveFactor at 1: brighter is clipped (docs)
        emissive, factor = srgb_encode(maps.emissive[..., :3]), (1.0, 1.0, 1.0)
    return Images(to_u8(base), None if orm is None else to_u8(orm), None if normal is None else to_u8(normal),
                  None if emissive is None else to_u8(emissive), factor, has_occ)


def packs(src: Source, gs: list[Group], images: Images, workdir: Path, occlusion_texcoord: int = 0) -> list[MaterialPack]:
    """One MaterialPack per group (gather writes its fields) on the atlas PNGs written to ``workdir``."""
    from concurrent.futures import ThreadPoolExecutor

    todo = {"albedo": (images.base, "srgb"), "metallic_roughness": (images.orm, "linear"),
            "normal": (images.normal, "linear"), "emissive": (images.emissive, "srgb")}
    with ThreadPoolExecutor(4, thread_name_prefix="texprep-png") as pool:  # zlib lets go of the GIL
        jobs = {r: pool.submit(_tmap, r, px, cs, workdir) for r, (px, cs) in todo.items() if px is not None}
        maps = {r: j.result() for r, j in jobs.items()}
    slots: dict = {"baseColorTexture": {}}
    if images.orm is not None:
        slots["metallicRoughnessTexture"] = {}
        if images.occlusion:
            maps["occlusion"] = maps["metallic_roughness"]
            slots["occlusionTexture"] = {"strength": 1.0, **({"texCoord": 1} if occlusion_texcoord else {})}
    if images.normal is not None:
        slots["normalTexture"] = {"scale": 1.0}
    if images.emissive is not None:
        slots["emissiveTexture"] = {}
    out = []
    for g in gs:
        first: MaterialRecord = src.materials[g.materials[0]]
        pbr = {"baseColorFactor": [1.0, 1.0, 1.0, 1.0]}
        if images.orm is not None:
            pbr.update(metallicFactor=1.0, roughnessFactor=1.0)
        else:  # one factor pair for every material: kept as factors, no map
            pbr.update(metallicFactor=first.metallic, roughnessFactor=first.roughness)
        fields = {"alphaMode": first.alpha_mode, "doubleSided": first.double_sided, "pbr": pbr, "slots": slots}
        if first.alpha_mode == "MASK":
            fields["alphaCutoff"] = first.alpha_cutoff
        if images.emissive is not None:
            fields["emissiveFactor"] = list(images.emissive_factor)
        name = "+".join(src.materials[m].name for m in g.materials)[:120]
        out.append(MaterialPack(name, maps, (images.base.shape[1], images.base.shape[0]), None, {MANIFEST_KEY: fields}))
    return out
