"""Which UV sets become normalized UNSIGNED_SHORT, over which box (texprep/web/geometry.py).

A set in [0, 1] is stored as it is; otherwise over the UV box of every primitive of its material,
the box going into KHR_texture_transform of each texture that reads the set, only when none has a
transform already and one step stays within UV_BOUND_TEXELS of the largest texture; else float.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from texprep.gltf import quantize as qz
from texprep.gltf.model import FLOAT, GltfModel
from texprep.web.source import accessor_array

UV_SLOTS = (("pbrMetallicRoughness", "baseColorTexture"), ("pbrMetallicRoughness", "metallicRoughnessTexture"),
            (None, "normalTexture"), (None, "occlusionTexture"), (None, "emissiveTexture"))


def _infos(material: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    for group, slot in UV_SLOTS:
        holder = material.get(group, {}) if group else material
        info = holder.get(slot) if isinstance(holder, dict) else None
        if isinstance(info, dict):
            out.append(info)
    return out


def plan_uvs(model: GltfModel, texels: int) -> dict[tuple[Any, str], tuple[np.ndarray, np.ndarray]]:
    """(material, TEXCOORD_n) -> (lo, span) of the UNSIGNED_SHORT grid, for the sets that may be quantized."""
    boxes: dict[tuple[Any, str], list[np.ndarray]] = {}
    for mesh in model.doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            for name, a in prim["attributes"].items():
                if name.startswith("TEXCOORD_") and model.doc["accessors"][a]["componentType"] == FLOAT:
                    uv = accessor_array(model, a)
                    if len(uv):
                        lo, hi = qz.column_range(uv.astype(np.float64))
                        boxes.setdefault((prim.get("material"), name), []).append(np.stack([lo, hi]))
    plan = {}
    materials = model.doc.get("materials", [])
    for key, found in boxes.items():
        lo, hi = np.min([b[0] for b in found], axis=0), np.max([b[1] for b in found], axis=0)
        if lo.min() >= 0.0 and hi.max() <= 1.0:
            plan[key] = (np.zeros(2), np.ones(2))
            continue
        mat, name = key
        infos = [i for i in _infos(materials[mat]) if f"TEXCOORD_{i.get('texCoord', 0)}" == name] \
            if isinstance(mat, int) and 0 <= mat < len(materials) else []
        span = np.where(hi > lo, hi - lo, 1.0)
        if not infos or any("KHR_texture_transform" in (i.get("extensions") or {}) for i in infos) \
                or (span / (2 * qz.USHORT_MAX)).max() * max(texels, 1) > qz.UV_BOUND_TEXELS:
            continue
        plan[key] = (lo, span)
    return plan


def apply_uv_plan(model: GltfModel, plan: dict[tuple[Any, str], tuple[np.ndarray, np.ndarray]]) -> bool:
    """KHR_texture_transform (offset, scale) on the textures that read a set quantized over its box;
    True if any texture got one."""
    materials = model.doc.get("materials", [])
    moved = False
    for (mat, name), (lo, span) in plan.items():
        if not isinstance(mat, int) or (lo == 0).all() and (span == 1).all():
            continue
        for info in _infos(materials[mat]):
            if f"TEXCOORD_{info.get('texCoord', 0)}" == name:
                info.setdefault("extensions", {})["KHR_texture_transform"] = {
                    "offset": [float(lo[0]), float(lo[1])], "scale": [float(span[0]), float(span[1])]}
                moved = True
    return moved
