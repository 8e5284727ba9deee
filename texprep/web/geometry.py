"""Web geometry: each triangle primitive welded, simplified, reordered and quantized, in place.

Weld: vertices equal bit for bit merge. Simplify (``simplify_error``): texprep/web/lod.py's call
with no seam lock and no attribute metric. Reorder: vertex cache, then fetch (meshoptimizer).
Quantization is KHR_mesh_quantization with texprep's rules (texprep/gltf/quantize.py, the bounds
in docs/gltf.md), measured per attribute:
- POSITION: one SHORT grid of ``position_bits`` per mesh (all its primitives share the node's
  dequantization); the mesh moves to a new child of each node that placed it, carrying
  translation + uniform scale, so the parent's transform, children and animation stay as they
  were. A texprep glb's 16-bit grid is coarsened instead. Skinned meshes and meshes with morph
  targets keep float positions (their joints / deltas would need the grid too).
- NORMAL / TANGENT: normalized BYTE (padded to 4 bytes).
- TEXCOORD_n: normalized UNSIGNED_SHORT where texprep/web/uvplan.py allows, else float.
Other attributes, and those already stored as integers, are kept as they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from texprep.gltf import quantize as qz
from texprep.gltf.model import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOAT, GltfModel
from texprep.web.source import accessor_array
from texprep.web.uvplan import apply_uv_plan, plan_uvs

TRIANGLES = 4


@dataclass
class GeometryStats:
    primitives: int = 0
    triangles: int = 0
    vertices_before: int = 0
    vertices_after: int = 0
    position_max: float = 0.0  # model units, largest over meshes
    position_fraction: float = 0.0  # of the mesh's largest extent
    normal_max_deg: float = 0.0
    tangent_max_deg: float = 0.0
    uv_max_texels: float = 0.0
    float_kept: list[str] = field(default_factory=list)


def _set(model: GltfModel, index: int | None, data: np.ndarray, gl_type: str, target: int | None,
         normalized: bool = False, minmax: bool = False) -> int:
    """Accessor ``index`` replaced in place by ``data`` (a new accessor if None).

    Vertex rows of 1- or 2-byte components are padded to a multiple of 4 bytes (the alignment
    KHR_mesh_quantization and meshopt's ATTRIBUTES mode need); the accessor reads the first columns.
    """
    if target == ARRAY_BUFFER and data.ndim == 2 and (data.shape[1] * data.itemsize) % 4:
        width = -(-data.shape[1] * data.itemsize // 4) * 4 // data.itemsize
        padded = np.zeros((len(data), width), data.dtype)
        padded[:, : data.shape[1]] = data
        data = padded
    new = model.add_accessor(data, gl_type, target, minmax=minmax, normalized=normalized)
    acc = model.doc["accessors"].pop(new)
    if index is None:
        return model.append("accessors", acc)
    old = model.doc["accessors"][index]
    acc.update({k: old[k] for k in ("name", "extras") if k in old})
    model.doc["accessors"][index] = acc
    return index


def _uses(model: GltfModel) -> dict[int, int]:
    """How many times each accessor is referenced by a primitive (attributes, indices, targets)."""
    count: dict[int, int] = {}
    for mesh in model.doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            refs = [*prim.get("attributes", {}).values(), prim.get("indices")]
            refs += [a for t in prim.get("targets", []) for a in t.values()]
            for a in refs:
                if isinstance(a, int):
                    count[a] = count.get(a, 0) + 1
    return count


def _skinned_meshes(model: GltfModel) -> set[int]:
    return {n["mesh"] for n in model.doc.get("nodes", []) if "mesh" in n and "skin" in n}


def _largest_texture(model: GltfModel) -> int:
    from texprep.web.textures import image_size

    sizes = [image_size(model.blobs[im["bufferView"]].data) for im in model.doc.get("images", []) if "bufferView" in im]
    return max((max(s) for s in sizes if s), default=0)


def _simplified(arrays: dict[str, np.ndarray], attrs: dict[str, int], model: GltfModel, indices: np.ndarray,
                max_error: float) -> np.ndarray:
    """The primitive's indices after simplification within ``max_error`` (relative to its extent),
    borders locked, seams kept by meshoptimizer's rule, no UV face turned over (texprep/web/lod.py)."""
    from texprep.web import lod

    norm = {k: bool(model.doc["accessors"][a].get("normalized")) for k, a in attrs.items()}
    uv = lod.as_float(arrays["TEXCOORD_0"], norm["TEXCOORD_0"]) if "TEXCOORD_0" in arrays else None
    nrm = lod.as_float(arrays["NORMAL"], norm["NORMAL"]) if "NORMAL" in arrays else None
    del nrm  # positions-only error, as glTF-Transform's optimize measures it; UV flips still refused
    pos = arrays["POSITION"].astype(np.float64)
    kept, _ = lod.simplify(pos, indices.reshape(-1, 3), None, 0.0, None, uv, max_error=max_error,
                           lock_seams=False)
    return kept.reshape(-1) if len(kept) else indices


def _welded(arrays: dict[str, np.ndarray], indices: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Vertices equal in every attribute (bit for bit) merged into one: (arrays, indices, kept rows)."""
    n = len(next(iter(arrays.values())))
    rows = np.ascontiguousarray(np.hstack([np.ascontiguousarray(a).view(np.uint8).reshape(n, -1) for a in arrays.values()]))
    _, first, inverse = np.unique(rows.view(np.dtype((np.void, rows.shape[1]))).reshape(-1),
                                  return_index=True, return_inverse=True)
    if len(first) == n:
        return arrays, indices, np.arange(n)
    return {k: v[first] for k, v in arrays.items()}, inverse.reshape(-1)[indices], first


def grid(p: np.ndarray, bits: int) -> qz.Positions:
    """Positions on a uniform grid of ``bits``-bit signed steps (texprep/gltf/quantize.py at 16)."""
    p = np.asarray(p, np.float64)
    top = (1 << (bits - 1)) - 1
    lo, hi = qz.column_range(p)
    centre = (lo + hi) / 2.0
    extent = float((hi - lo).max())
    step = extent / (2 * top) if extent > 0 else 1.0
    q = np.clip(np.rint((p - centre) / step), -top, top)
    data = np.zeros((len(q), 4), "<i2")
    data[:, :3] = q
    d = q * step + centre - p
    err = float(np.sqrt(np.einsum("ij,ij->i", d, d).max())) if len(d) else 0.0
    return qz.Positions(data, tuple(float(c) for c in centre), step, err, extent)


def _coarsen_in_place(model: GltfModel, mi: int, shift: int, stats: GeometryStats) -> bool:
    """A mesh already on a SHORT grid (a texprep glb: its own node, uniform scale, no children)
    moved to a grid ``2 ** shift`` times coarser; the error added is measured in model units."""
    nodes = [n for n in model.doc.get("nodes", []) if n.get("mesh") == mi]
    prims = model.doc["meshes"][mi].get("primitives", [])
    accs = [model.doc["accessors"][p["attributes"]["POSITION"]] for p in prims]
    if not nodes or not prims or any(a.get("componentType") != 5122 or a.get("normalized") for a in accs):
        return False
    scale = nodes[0].get("scale")
    if not (isinstance(scale, list) and len(scale) == 3 and scale[0] == scale[1] == scale[2]) or any(
            n.get("children") or n.get("scale") != scale or "matrix" in n or "rotation" in n for n in nodes):
        return False
    f = float(1 << shift)
    worst = 0.0
    for p in prims:
        a = p["attributes"]["POSITION"]
        q = accessor_array(model, a).astype(np.float64)
        c = np.rint(q / f)
        worst = max(worst, float(np.linalg.norm(c * f - q, axis=1).max()) * scale[0] if len(q) else 0.0)
        _set(model, a, c.astype("<i2"), "VEC3", ARRAY_BUFFER, minmax=True)
    for n in nodes:
        n["scale"] = [scale[0] * f] * 3
    extent = float(np.ptp(np.concatenate([accessor_array(model, p["attributes"]["POSITION"]) for p in prims]),
                          axis=0).max()) * scale[0] * f
    stats.position_max = max(stats.position_max, worst)
    stats.position_fraction = max(stats.position_fraction, worst / extent if extent else 0.0)
    return True


def optimize_geometry(model: GltfModel, *, reorder: bool, quantize: bool, simplify_error: float | None = None,
                      weld: bool = True, position_bits: int = 16) -> GeometryStats:
    """Simplify (within ``simplify_error``), reorder and quantize every triangle primitive in place."""
    from texprep.web import meshopt

    stats = GeometryStats()
    uses = _uses(model)
    skinned = _skinned_meshes(model)
    texels = _largest_texture(model)
    grids: dict[int, qz.Positions] = {}
    uv_plan = plan_uvs(model, texels) if quantize else {}
    for mi, mesh in enumerate(model.doc.get("meshes", [])):
        prims = mesh.get("primitives", [])
        floats = [accessor_array(model, p["attributes"]["POSITION"]) for p in prims if "POSITION" in p["attributes"]]
        quant_pos = (quantize and floats and all(f.dtype == np.float32 for f in floats) and mi not in skinned
                     and not any(p.get("targets") for p in prims))
        if quant_pos:
            grids[mi] = grid(np.concatenate(floats), position_bits)  # one grid: the whole mesh's box
        elif quantize and position_bits < 16 and _coarsen_in_place(model, mi, 16 - position_bits, stats):
            pass  # a texprep glb's 16-bit grid, 2 ** shift steps merged (its node's scale follows)
        start = 0
        for prim in prims:
            attrs = prim["attributes"]
            n = model.doc["accessors"][attrs["POSITION"]]["count"]
            stats.primitives += 1
            stats.vertices_before += n
            shared = any(uses.get(a, 0) > 1 for a in [*attrs.values(), prim.get("indices")] if a is not None)
            arrays = {k: accessor_array(model, a) for k, a in attrs.items()}
            targets = [{k: accessor_array(model, a) for k, a in t.items()} for t in prim.get("targets", [])]
            indices = (accessor_array(model, prim["indices"])[:, 0].astype(np.int64) if "indices" in prim
                       else np.arange(n, dtype=np.int64))
            triangles = prim.get("mode", TRIANGLES) == TRIANGLES
            rows = np.arange(start, start + n)  # each vertex's row in the mesh's grid
            if weld and not targets and len(indices):
                arrays, indices, first = _welded(arrays, indices)
                rows, n = rows[first], len(first)
            if simplify_error and triangles and len(indices) and len(indices) % 3 == 0:
                indices = _simplified(arrays, attrs, model, indices, simplify_error)
            if reorder and triangles and len(indices) and len(indices) % 3 == 0:
                indices, remap, n = meshopt.reorder(indices, n)
                keep = remap >= 0
                order = np.argsort(remap[keep])
                arrays = {k: v[keep][order] for k, v in arrays.items()}
                targets = [{k: v[keep][order] for k, v in t.items()} for t in targets]
                rows = rows[keep][order]
            rows = rows if quant_pos else None
            start += model.doc["accessors"][attrs["POSITION"]]["count"]
            stats.vertices_after += n
            stats.triangles += len(indices) // 3 if triangles else 0

            def put(name: str, data: np.ndarray, gl_type: str, normalized: bool = False, minmax: bool = False,
                    target: dict[str, int] = attrs, shared: bool = shared) -> None:
                """Replace the accessor in place, or add a new one when another primitive shares it."""
                old = target[name]
                target[name] = _set(model, None if shared else old, data, gl_type, ARRAY_BUFFER, normalized, minmax)

            for name, arr in arrays.items():
                gl_type = model.doc["accessors"][attrs[name]]["type"]
                acc = model.doc["accessors"][attrs[name]]
                if name == "POSITION" and rows is not None:
                    put(name, grids[mi].data[rows], "VEC3", minmax=True)
                elif quantize and name == "NORMAL" and arr.dtype == np.float32:
                    data, angle = qz.unit_bytes(arr, pad=True)
                    stats.normal_max_deg = max(stats.normal_max_deg, angle)
                    put(name, data, "VEC3", normalized=True)
                elif quantize and name == "TANGENT" and arr.dtype == np.float32:
                    data, angle = qz.tangent_bytes(arr)
                    stats.tangent_max_deg = max(stats.tangent_max_deg, angle)
                    put(name, data, "VEC4", normalized=True)
                elif quantize and name.startswith("TEXCOORD_") and arr.dtype == np.float32 and \
                        (plan := uv_plan.get((prim.get("material"), name))) is not None:
                    lo, span = plan
                    q = np.clip(np.rint((arr - lo) / span * qz.USHORT_MAX), 0, qz.USHORT_MAX)
                    err = np.abs(lo + span * q / qz.USHORT_MAX - arr).max(axis=0) if len(arr) else np.zeros(2)
                    stats.uv_max_texels = max(stats.uv_max_texels, float(err.max()) * texels)
                    put(name, q.astype("<u2"), "VEC2", normalized=True)
                else:
                    if quantize and arr.dtype == np.float32 and name not in stats.float_kept:
                        stats.float_kept.append(name)
                    put(name, arr, gl_type, normalized=bool(acc.get("normalized")), minmax=name == "POSITION")
            for t, tarr in zip(prim.get("targets", []), targets, strict=True):
                for name, arr in tarr.items():
                    put(name, arr, model.doc["accessors"][t[name]]["type"], minmax=name == "POSITION", target=t)
            dtype = "<u2" if n < 65535 else "<u4"
            data = indices.astype(dtype)
            index = prim.get("indices") if not shared else None
            prim["indices"] = _set(model, index, data, "SCALAR", ELEMENT_ARRAY_BUFFER)
        if mi in grids:
            g = grids[mi]
            stats.position_max = max(stats.position_max, g.max_error)
            stats.position_fraction = max(stats.position_fraction, g.max_error / g.extent if g.extent else 0.0)
    if grids:
        _place_grids(model, grids)
        _require(model, "KHR_mesh_quantization")
    if uv_plan and apply_uv_plan(model, uv_plan):
        _require(model, "KHR_texture_transform")
    if quantize and (stats.normal_max_deg or stats.tangent_max_deg or any(
            a.get("componentType") != FLOAT for a in model.doc.get("accessors", []))):
        _require(model, "KHR_mesh_quantization")
    return stats


def _require(model: GltfModel, extension: str) -> None:
    for key in ("extensionsUsed", "extensionsRequired"):
        if extension not in model.doc.setdefault(key, []):
            model.doc[key].append(extension)


def _place_grids(model: GltfModel, grids: dict[int, qz.Positions]) -> None:
    """Each node placing a quantized mesh hands it to a new child with the grid's translation + scale."""
    nodes = model.doc.get("nodes", [])
    for node in list(nodes):
        mi = node.get("mesh")
        if mi not in grids:
            continue
        g = grids[mi]
        child = {"mesh": node.pop("mesh"), "translation": list(g.translation), "scale": [g.step] * 3}
        if "weights" in node:
            child["weights"] = node.pop("weights")
        if "name" in node:
            child["name"] = f"{node['name']}"
        nodes.append(child)
        node.setdefault("children", []).append(len(nodes) - 1)
