"""Test helpers: run the reference MikkTSpace (npm, WASM) and read meshes out of glTF files."""

from __future__ import annotations

import re
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from node_tools import require_node_module

_COMPONENTS = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def reference_corner_tangents(positions, normals, uvs, indices) -> tuple[np.ndarray, float]:
    """(F, 3, 4) tangents from the npm package on the unwelded triangles, and its kernel ms."""
    node_dir = require_node_module("mikktspace")
    idx = np.asarray(indices, np.int64).reshape(-1, 3)
    blob = np.concatenate([np.asarray(a, "<f4")[idx].ravel() for a in (positions, normals, uvs)])
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.bin", Path(tmp) / "out.bin"
        blob.tofile(src)
        run = subprocess.run(
            ["node", str(node_dir / "mikktspace_ref.mjs"), str(src), str(dst)],
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        if run.returncode != 0:
            raise RuntimeError(f"mikktspace_ref.mjs failed: {run.stderr.strip()}")
        out = np.fromfile(dst, "<f4").astype(np.float64).reshape(-1, 3, 4)
    ms = float(re.search(r"wasm_ms=([\d.]+)", run.stderr).group(1))
    return out, ms


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between the xyz parts of two tangent arrays (..., >=3)."""
    a, b = a[..., :3], b[..., :3]
    la, lb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    cos = np.einsum("...i,...i->...", a, b) / np.maximum(la * lb, 1e-300)
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return np.where((la == 0) & (lb == 0), 0.0, ang)  # both zero (a sliver's corner): agree


def compare(ours: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """Mean / 99th percentile angle (degrees) and share of corners with the same sign of w."""
    ang = angle_deg(ours, ref).ravel()
    same = np.sign(ours[..., 3]) == np.sign(ref[..., 3])
    return {
        "mean": float(ang.mean()),
        "p99": float(np.percentile(ang, 99)),
        "max": float(ang.max()),
        "same_w": float(same.mean()),
    }


def _accessor(gltf, blobs: list[bytes], index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    dtype = np.dtype(_COMPONENTS[acc.componentType]).newbyteorder("<")
    width = _WIDTH[acc.type]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    stride = view.byteStride or dtype.itemsize * width
    raw = np.frombuffer(
        blobs[view.buffer],
        np.uint8,
        count=stride * (acc.count - 1) + dtype.itemsize * width,
        offset=start,
    )
    rows = np.lib.stride_tricks.as_strided(raw, (acc.count, dtype.itemsize * width), (stride, 1))
    out = np.ascontiguousarray(rows).view(dtype).reshape(acc.count, width).astype(np.float64)
    if acc.normalized:
        out /= np.iinfo(dtype).max
    return out


def load_gltf_primitives(path: Path) -> list[dict[str, np.ndarray | None]]:
    """Every triangle primitive of a .gltf/.glb: positions, normals, uvs, tangents, indices."""
    import pygltflib

    gltf = pygltflib.GLTF2().load(str(path))
    blobs = []
    for buf in gltf.buffers:
        blobs.append(
            gltf.binary_blob() if buf.uri is None else (path.parent / buf.uri).read_bytes()
        )
    prims = []
    for mesh in gltf.meshes:
        for prim in mesh.primitives:
            if prim.mode not in (None, 4):
                continue
            at = prim.attributes
            get = lambda i: None if i is None else _accessor(gltf, blobs, i)  # noqa: E731
            pos = get(at.POSITION)
            idx = get(prim.indices)
            idx = np.arange(len(pos)) if idx is None else idx.ravel()
            prims.append(
                {
                    "name": mesh.name,
                    "positions": pos,
                    "normals": get(at.NORMAL),
                    "uvs": get(at.TEXCOORD_0),
                    "tangents": get(at.TANGENT),
                    "indices": idx.astype(np.int64).reshape(-1, 3),
                }
            )
    return prims
