"""Gather the transferred asset: one primitive per material group, all on the one atlas, and
write it through texprep's glb path (ownership checked before the work, atomic write, stamp)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from texprep.gltf.model import GltfModel
from texprep.types import Asset, MaterialPack, Mesh

COMMAND = "bake.transfer"  # the stamp in asset.extras.texprep: which outputs a rerun may replace


def submesh(mesh: Mesh, faces: np.ndarray) -> Mesh:
    """The faces selected by the boolean ``faces`` with only the vertices they use."""
    idx = mesh.indices[faces]
    used, inverse = np.unique(idx.ravel(), return_inverse=True)

    def take(a):
        return None if a is None else a[used]

    return Mesh(mesh.positions[used], inverse.reshape(-1, 3), normals=take(mesh.normals), uvs=take(mesh.uvs),
                tangents=take(mesh.tangents), name=mesh.name, uvs1=take(mesh.uvs1))


def gather_groups(mesh: Mesh, parts: list[tuple[np.ndarray, MaterialPack]]) -> GltfModel:
    """texprep.gltf.gather of the first group, the others appended as primitives of its mesh."""
    from texprep.gltf.gather import _gather_primitive, gather
    from texprep.gltf.source_material import gather_material

    if len(parts) == 1:
        return gather(Asset(mesh, parts[0][1]))
    first, pack = parts[0]
    model = gather(Asset(submesh(mesh, first), pack))
    for faces, pack in parts[1:]:
        prim = _gather_primitive(model, submesh(mesh, faces))
        prim["material"] = gather_material(model, pack)
        model.doc["meshes"][0]["primitives"].append(prim)
    return model


def write(model: GltfModel, out: Path) -> Path:
    from texprep.gltf import write_model

    return write_model(model, out, command=COMMAND)
