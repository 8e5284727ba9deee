"""Small glTF scenes for the transfer tests, written straight through texprep.gltf.model (so each
test picks the texture features it needs: UV sets, KHR_texture_transform, sampler wraps)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from texprep.gltf.encode import encode_glb
from texprep.gltf.model import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, GltfModel


def grid(n: int = 8, z: float = 0.0, offset=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """An n x n quad grid over [0, 1]^2 (+ offset) at height z, facing +z: (positions, faces)."""
    t = np.linspace(0.0, 1.0, n + 1)
    x, y = np.meshgrid(t, t)
    pos = np.column_stack([x.ravel() + offset[0], y.ravel() + offset[1], np.full(x.size, z)])
    i = np.arange(n)
    a = (i[:, None] * (n + 1) + i[None, :]).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + n + 2]), np.column_stack([a, a + n + 2, a + n + 1])])
    return pos, faces


def png(px: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(np.asarray(px, np.uint8)).save(out, format="PNG")
    return out.getvalue()


class Scene:
    """A glTF under construction: primitives (each its own node) and materials."""

    def __init__(self) -> None:
        self.model = GltfModel(doc={"asset": {"version": "2.0", "generator": "texprep tests"}})
        self.prims: list[dict[str, Any]] = []

    def texture(self, px: np.ndarray, wrap: tuple[int, int] = (10497, 10497)) -> int:
        image = self.model.append("images", {"bufferView": self.model.add_blob(png(px)), "mimeType": "image/png"})
        sampler = self.model.append("samplers", {"magFilter": 9729, "minFilter": 9987, "wrapS": wrap[0], "wrapT": wrap[1]})
        return self.model.append("textures", {"source": image, "sampler": sampler})

    def material(self, material: dict[str, Any]) -> int:
        return self.model.append("materials", material)

    def primitive(self, positions, faces, uv_gltf=None, material: int | None = None, normals=None) -> None:
        pos = np.asarray(positions, "<f4")
        attrs = {"POSITION": self.model.add_accessor(pos, "VEC3", ARRAY_BUFFER, minmax=True)}
        if normals is None:
            normals = np.tile([0.0, 0.0, 1.0], (len(pos), 1))
        attrs["NORMAL"] = self.model.add_accessor(np.asarray(normals, "<f4"), "VEC3", ARRAY_BUFFER)
        if uv_gltf is not None:
            attrs["TEXCOORD_0"] = self.model.add_accessor(np.asarray(uv_gltf, "<f4"), "VEC2", ARRAY_BUFFER)
        prim = {"attributes": attrs, "mode": 4,
                "indices": self.model.add_accessor(np.asarray(faces, "<u4").ravel(), "SCALAR", ELEMENT_ARRAY_BUFFER)}
        if material is not None:
            prim["material"] = material
        self.prims.append(prim)

    def write(self, path: Path) -> Path:
        doc = self.model.doc
        doc["meshes"] = [{"primitives": [p]} for p in self.prims]
        doc["nodes"] = [{"mesh": i} for i in range(len(self.prims))]
        doc["scenes"] = [{"nodes": list(range(len(self.prims)))}]
        doc["scene"] = 0
        if any("KHR_texture_transform" in str(m) for m in doc.get("materials", [])):
            doc["extensionsUsed"] = ["KHR_texture_transform"]
        path.write_bytes(encode_glb(self.model))
        return path


def baked_image(glb: Path, slot: str) -> np.ndarray:
    """The decoded image of ``slot`` (baseColorTexture, normalTexture, ...) of material 0."""
    from texprep.gltf.read import read_document

    doc, bin_chunk = read_document(glb)
    mat = doc["materials"][0]
    info = mat.get("pbrMetallicRoughness", {}).get(slot) or mat[slot]
    view = doc["bufferViews"][doc["images"][doc["textures"][info["index"]]["source"]]["bufferView"]]
    data = bytes(bin_chunk[view.get("byteOffset", 0): view.get("byteOffset", 0) + view["byteLength"]])
    return np.asarray(Image.open(io.BytesIO(data)))


def samples_at(glb: Path, slot: str, positions: np.ndarray) -> np.ndarray:
    """The baked ``slot`` texel (nearest) at surface points ``positions`` of a z = const plane
    output (each point located in its triangle, its new uv interpolated)."""
    from texprep.geometry.io import load_mesh

    mesh = load_mesh(glb)
    img = baked_image(glb, slot)
    uv = interpolate(mesh, positions, mesh.uvs)
    h, w = img.shape[:2]
    col = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    row = np.clip(((1 - uv[:, 1]) * h).astype(int), 0, h - 1)
    return img[row, col]


def interpolate(mesh, points: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (per vertex) at ``points`` on a planar (xy) mesh, by barycentric coordinates."""
    tri = mesh.positions[mesh.indices][:, :, :2]
    out = np.zeros((len(points), values.shape[1]))
    for k, p in enumerate(points[:, :2]):
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        v0, v1, v2 = b - a, c - a, p - a
        d = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            l1 = (v2[:, 0] * v1[:, 1] - v2[:, 1] * v1[:, 0]) / d
            l2 = (v0[:, 0] * v2[:, 1] - v0[:, 1] * v2[:, 0]) / d
        inside = np.flatnonzero((l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1 + 1e-9) & (np.abs(d) > 0))
        f = inside[0]
        w = np.array([1 - l1[f] - l2[f], l1[f], l2[f]])
        out[k] = w @ values[mesh.indices[f]]
    return out


def cube(n: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A unit cube centred at 0.5 from six n x n grids: (positions, faces, normals, local uv)."""
    base, faces = grid(n)
    pos, fs, nrm, uvs = [], [], [], []
    # (axis permutation, sign) per side: the grid's (x, y, 0) turned onto the side, wound outward
    sides = [(np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]]), 1), (np.array([[0, 0, 1], [0, 1, 0], [1, 0, 0]]), 0),
             (np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]]), 1), (np.array([[1, 0, 0], [0, 0, 1], [0, 1, 0]]), 0),
             (np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]]), 1), (np.array([[0, 1, 0], [1, 0, 0], [0, 0, 1]]), 0)]
    for perm, high in sides:
        local = base.copy()
        local[:, 2] = float(high)
        p = local @ perm
        normal = np.zeros(3)
        normal[np.argmax(perm[2])] = 1.0 if high else -1.0
        f = faces
        e1, e2 = p[f[0, 1]] - p[f[0, 0]], p[f[0, 2]] - p[f[0, 0]]
        if np.cross(e1, e2) @ normal < 0:
            f = f[:, [0, 2, 1]]
        fs.append(f + sum(len(q) for q in pos))
        pos.append(p)
        nrm.append(np.tile(normal, (len(p), 1)))
        uvs.append(base[:, :2])
    return np.vstack(pos), np.vstack(fs), np.vstack(nrm), np.vstack(uvs)
