"""Per-primitive materials of a glTF for the renderer (unwrap keeps single-material files only).

``primitive_materials(model, workdir)`` gives, for a glTF whose primitives use more than one
material, one ``Part`` per primitive: its face range in the merged mesh of
``texprep.geometry.io.load_mesh`` (primitives concatenated in ``read_primitives`` order, empty
ones skipped) and its material as a MaterialPack, read by the same code as
``texprep.gltf.source_material`` (None where glTF's default material applies or the material
cannot be drawn: a second UV set, a texture transform, no PNG/JPEG source).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.types import MaterialPack

PARTS_KEY = "primitive_materials"  # Asset.meta key the renderer reads


@dataclass(frozen=True)
class Part:
    first_face: int
    n_faces: int
    material: MaterialPack | None


def primitive_materials(model: str | Path, workdir: str | Path) -> tuple[list[Part], np.ndarray] | None:
    """One Part per non-empty triangle primitive and the merged mesh's UVs, zero where a primitive
    has none (load_mesh drops a partial set); None for a non-glTF or a one-material file."""
    from texprep.gltf import source_material as sm
    from texprep.gltf.read import read_primitives

    model = Path(model)
    if model.suffix.lower() not in (".gltf", ".glb"):
        return None
    prims = [p for p in read_primitives(model) if len(p.faces)]
    if len({p.material for p in prims}) < 2:
        return None
    doc, bin_chunk = sm._document(model)
    packs: dict[int, MaterialPack | None] = {}
    for index in sorted({p.material for p in prims if p.material is not None}):
        # the document as if every primitive used this one material: source_material reads it
        one = {**doc, "meshes": [{"primitives": [{"material": index}]}]}
        try:
            found = sm._read(model, one, bin_chunk, Path(workdir) / f"material-{index}", True)
        except (AttributeError, TypeError, KeyError, ValueError) as exc:  # malformed material JSON
            raise InputError(f"cannot read material {index} ({type(exc).__name__}: {exc})", model) from None
        packs[index] = found.pack if found is not None else None
    parts, first = [], 0
    for p in prims:
        parts.append(Part(first, len(p.faces), packs.get(p.material) if p.material is not None else None))
        first += len(p.faces)
    uvs = np.concatenate([p.uvs if p.uvs is not None else np.zeros((len(p.positions), 2)) for p in prims])
    return parts, uvs


def with_uv1(mesh, model: str | Path):
    """``mesh`` with the file's TEXCOORD_1 as ``uvs1`` (v up) when ``model`` is a one-primitive glTF
    that has it and the mesh still has that primitive's vertices; else ``mesh`` unchanged. The set
    a baked occlusion map reads (``occlusionTexture.texCoord = 1``, stage bake.ao)."""
    from texprep.gltf.read import Buffers, accessor, read_document

    if mesh.uvs is None or mesh.uvs1 is not None or Path(model).suffix.lower() not in (".gltf", ".glb"):
        return mesh
    doc, bin_chunk = read_document(model)
    prims = [p for m in doc.get("meshes", []) for p in m.get("primitives", [])]
    attrs = prims[0].get("attributes", {}) if len(prims) == 1 and isinstance(prims[0], dict) else {}
    if "TEXCOORD_1" not in attrs:
        return mesh
    uv = accessor(doc, attrs["TEXCOORD_1"], Buffers(doc, bin_chunk, Path(model)), Path(model), "TEXCOORD_1")
    if uv.shape != (mesh.n_vertices, 2) or not np.isfinite(uv).all():
        return mesh
    return mesh.replace(uvs1=np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]))
