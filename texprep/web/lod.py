"""LOD levels: each triangle primitive simplified at the given ratios, written as MSFT_lod.

meshoptimizer's ``simplify_with_attributes`` (positions + UVs + normals in the metric) with
- UV seams locked: every vertex whose position another vertex of the primitive shares (a seam
  or hard-edge split) is in ``vertex_lock``, so seams keep their vertices and their UVs;
- material borders locked: each primitive is simplified alone with SIMPLIFY_LOCK_BORDER, so the
  open edges where it meets another material's primitive do not move.
A level only drops triangles and re-indexes the level-0 vertices (no new vertex exists), so its
primitives share level 0's vertex accessors and add one index accessor each.

One glb with MSFT_lod (not separate files): the levels reuse level 0's vertex data, so the file
grows only by index buffers, and one file stays whole or not at all (texprep/atomic.py).
Each level's error: the sampled symmetric Hausdorff distance to level 0 (texprep/web/hausdorff.py),
in model units and % of the bounding-box diagonal; its UV distortion: L2 stretch and flipped
faces (texprep.metrics.distortion.l2_and_flips) against level 0's.
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

from texprep.gltf.model import ELEMENT_ARRAY_BUFFER, GltfModel
from texprep.web.source import accessor_array

LOD_EXT = "MSFT_lod"
UV_WEIGHT = 1.0
NORMAL_WEIGHT = 0.5
MAX_ROUNDS = 8  # re-simplify with flipped faces' corners locked at most this often


def _float(model: GltfModel, index: int) -> np.ndarray:
    """An accessor as float64 in its stored units (normalized ints scaled to -1..1 / 0..1)."""
    return as_float(accessor_array(model, index), bool(model.doc["accessors"][index].get("normalized")))


def seam_lock(positions: np.ndarray) -> np.ndarray:
    """1 for every vertex whose position another vertex shares (bit-exact), else 0."""
    _, inverse, counts = np.unique(positions, axis=0, return_inverse=True, return_counts=True)
    return (counts[inverse.reshape(-1)] > 1).astype(np.uint8)


def _uv_area(uvs: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = uvs[faces[:, 0]], uvs[faces[:, 1]], uvs[faces[:, 2]]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def uv_flips(uvs: np.ndarray, faces: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Kept faces whose UV orientation opposes the one their corners had in the source (or is zero)."""
    area = _uv_area(uvs, faces)
    side = np.zeros(len(uvs))
    for k in range(3):
        np.add.at(side, faces[:, k], np.sign(area))
    new = _uv_area(uvs, kept)
    expect = np.sign(side[kept].sum(axis=1))
    return (new == 0) | (np.sign(new) * expect < 0)


def simplify(positions: np.ndarray, faces: np.ndarray, attrs: np.ndarray | None, ratio: float,
             weights: np.ndarray | None = None, uvs: np.ndarray | None = None,
             max_error: float = 1.0, lock_seams: bool = True) -> tuple[np.ndarray, float]:
    """(kept faces (m, 3), meshoptimizer's relative error) of one primitive at ``ratio`` of its triangles.

    ``lock_seams`` False leaves seams to meshoptimizer's own rule (a seam vertex may only slide
    along its seam). With ``uvs``, a level whose UV faces turn over is simplified again with the source 1-ring of
    those faces' corners locked too, until none does (at most MAX_ROUNDS; the last round's flips
    are then reported).
    """
    lock = seam_lock(positions) if lock_seams else np.zeros(len(positions), np.uint8)
    for _ in range(MAX_ROUNDS):
        kept, err = _simplify_once(positions, faces, attrs, ratio, weights, lock, max_error)
        bad = uv_flips(uvs, faces, kept) if uvs is not None and len(kept) else np.zeros(0, bool)
        if not bad.any():
            break
        # the flip came from collapsing neighbours into these corners: lock their source 1-ring
        # (a ring wider each round, as the locked corners' rings take in the next flips)
        corners = np.zeros(len(positions), bool)
        corners[kept[bad].reshape(-1)] = True
        ring = faces[corners[faces].any(axis=1)].reshape(-1)
        lock[ring] = 1
    return kept, err


def _simplify_once(positions: np.ndarray, faces: np.ndarray, attrs: np.ndarray | None, ratio: float,
                   weights: np.ndarray | None, lock: np.ndarray, max_error: float) -> tuple[np.ndarray, float]:
    from texprep.web.deps import meshopt_lib, meshoptimizer

    mo = meshoptimizer()
    idx = np.ascontiguousarray(faces.reshape(-1), np.uint32)
    pos = np.ascontiguousarray(positions, np.float32)
    target = int(len(faces) * ratio) * 3
    out = np.zeros(len(idx), np.uint32)
    err = np.zeros(1, np.float32)
    lock = np.ascontiguousarray(lock, np.uint8)
    options = mo.SIMPLIFY_LOCK_BORDER
    if attrs is None:
        attrs, weights = np.zeros((len(pos), 1), np.float32), np.zeros(1, np.float32)
    attrs = np.ascontiguousarray(attrs, np.float32)
    weights = np.ascontiguousarray(weights, np.float32)
    fn = meshopt_lib().meshopt_simplifyWithAttributes  # the package's wrapper sets no argtypes (floats fail)
    ptr, size = ctypes.c_void_p, ctypes.c_size_t
    fn.argtypes = [ptr, ptr, size, ptr, size, size, ptr, size, ptr, size, ptr, size, ctypes.c_float,
                   ctypes.c_uint, ptr]
    fn.restype = size
    n = fn(out.ctypes.data, idx.ctypes.data, len(idx), pos.ctypes.data, len(pos), 12, attrs.ctypes.data,
           attrs.shape[1] * 4, weights.ctypes.data, len(weights), lock.ctypes.data, target, max_error, options,
           err.ctypes.data)
    kept = out[:n].reshape(-1, 3).astype(np.int64)
    cached = np.zeros(n, np.uint32)
    if n:
        mo.optimize_vertex_cache(cached, out[:n], n, len(pos))
        kept = cached.reshape(-1, 3).astype(np.int64)
    return kept, float(err[0])


def metric(uv: np.ndarray | None, normals: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The attributes simplify_with_attributes weighs (UVs over their span, normals) and the weights."""
    parts, weights = [], []
    if uv is not None:
        span = np.ptp(uv, axis=0).max() if len(uv) else 1.0
        parts.append(uv / (span or 1.0))
        weights += [UV_WEIGHT] * 2
    if normals is not None:
        parts.append(normals[:, :3])
        weights += [NORMAL_WEIGHT] * 3
    return (np.concatenate(parts, axis=1), np.asarray(weights)) if parts else (None, None)


def as_float(arr: np.ndarray, normalized: bool) -> np.ndarray:
    """Stored values as float64 (normalized integers scaled to -1..1 / 0..1)."""
    if arr.dtype.kind == "f" or not normalized:
        return arr.astype(np.float64)
    return np.maximum(arr.astype(np.float64) / float(np.iinfo(arr.dtype).max), -1.0)


def _uv_metrics(positions: np.ndarray, faces: np.ndarray, uvs: np.ndarray | None) -> dict[str, Any] | None:
    if uvs is None or not len(faces):
        return None
    from texprep.metrics.distortion import l2_and_flips

    try:
        return l2_and_flips(positions, faces, uvs)
    except Exception as exc:  # a degenerate level: report why rather than fail the export
        return {"error": str(exc)}


def add_lods(model: GltfModel, ratios: tuple[float, ...]) -> list[dict[str, Any]]:
    """Add one simplified mesh per ratio for every mesh of ``model`` and MSFT_lod on its nodes."""
    from texprep.web.hausdorff import hausdorff

    meshes = model.doc.get("meshes", [])
    report: list[dict[str, Any]] = []
    lod_meshes: dict[int, list[int]] = {}
    for mi in range(len(meshes)):
        mesh = meshes[mi]
        levels = [{"name": f"{mesh.get('name', f'mesh{mi}')}_lod{k + 1}", "primitives": []} for k in range(len(ratios))]
        figures = [{"mesh": mi, "ratio": r, "triangles_before": 0, "triangles": 0, "hausdorff": 0.0,
                    "diagonal": 0.0, "meshopt_error": 0.0, "uv": []} for r in ratios]
        for prim in mesh.get("primitives", []):
            if prim.get("mode", 4) != 4 or "indices" not in prim:
                for level in levels:
                    level["primitives"].append(dict(prim))
                continue
            attrs = prim["attributes"]
            pos = _float(model, attrs["POSITION"])
            faces = accessor_array(model, prim["indices"])[:, 0].astype(np.int64).reshape(-1, 3)
            uv = _float(model, attrs["TEXCOORD_0"]) if "TEXCOORD_0" in attrs else None
            nrm = _float(model, attrs["NORMAL"]) if "NORMAL" in attrs else None
            extra, weights = metric(uv, nrm)
            diag = float(np.linalg.norm(np.ptp(pos, axis=0)))
            base_uv = _uv_metrics(pos, faces, uv)
            for k, ratio in enumerate(ratios):
                kept, err = simplify(pos, faces, extra, ratio, weights, uv)
                data = kept.reshape(-1).astype("<u2" if len(pos) < 65535 else "<u4")
                index = model.add_accessor(data, "SCALAR", ELEMENT_ARRAY_BUFFER)
                levels[k]["primitives"].append({**{k2: v for k2, v in prim.items() if k2 != "indices"},
                                                "indices": index})
                f = figures[k]
                f["triangles_before"] += len(faces)
                f["triangles"] += len(kept)
                f["diagonal"] = max(f["diagonal"], diag)
                f["meshopt_error"] = max(f["meshopt_error"], err)
                if len(kept):
                    f["hausdorff"] = max(f["hausdorff"], hausdorff(pos, faces, pos, kept))
                f["uv"].append({"level0": base_uv, "lod": _uv_metrics(pos, kept, uv)})
        lod_meshes[mi] = [model.append("meshes", level) for level in levels]
        report += figures
    scale = _mesh_scales(model)
    for f in report:
        s = scale.get(f["mesh"], 1.0)  # quantized positions: grid steps -> model units
        f["hausdorff"] *= s
        f["diagonal"] *= s
        f["hausdorff_fraction"] = f["hausdorff"] / f["diagonal"] if f["diagonal"] else 0.0
        f["achieved_ratio"] = f["triangles"] / f["triangles_before"] if f["triangles_before"] else 0.0
    _link(model, lod_meshes)
    return report


def _mesh_scales(model: GltfModel) -> dict[int, float]:
    """mesh -> the uniform scale of the node that places it (a quantization grid's step), if one."""
    out = {}
    meshes, accessors = model.doc.get("meshes", []), model.doc.get("accessors", [])
    for node in model.doc.get("nodes", []):
        s = node.get("scale")
        prims = meshes[node["mesh"]].get("primitives", []) if "mesh" in node else []
        integer = bool(prims) and accessors[prims[0]["attributes"]["POSITION"]]["componentType"] != 5126
        if integer and isinstance(s, list) and len(s) == 3 and s[0] == s[1] == s[2]:
            out[node["mesh"]] = float(s[0])
    return out


def _link(model: GltfModel, lod_meshes: dict[int, list[int]]) -> None:
    """MSFT_lod on every node that places a mesh: ids of new nodes (same transform) with its levels."""
    nodes = model.doc.get("nodes", [])
    keys = ("translation", "rotation", "scale", "matrix")
    for node in list(nodes):
        levels = lod_meshes.get(node.get("mesh"))
        if not levels:
            continue
        ids = []
        for mesh in levels:
            nodes.append({"mesh": mesh, **{k: node[k] for k in keys if k in node}})
            ids.append(len(nodes) - 1)
        node.setdefault("extensions", {})[LOD_EXT] = {"ids": ids}
    if lod_meshes:
        model.doc["extensionsUsed"] = [*model.doc.get("extensionsUsed", []), LOD_EXT]
