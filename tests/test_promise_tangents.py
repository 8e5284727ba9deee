"""The .glb texprep writes carries tangents that agree with its own UVs, read back without texprep.

The expectation comes from the file alone: per face, dP/du and dP/dv solved from POSITION and
TEXCOORD_0; TANGENT.xyz must point along +u, and since glTF's bitangent is cross(N, T) * w and
glTF's v runs down the image, w must be -sign(det[dP/du, dP/dv, N]) in the file's own uvs.
A sign flipped anywhere (MikkTSpace core, the glTF conversion, the v flip in gather) fails here.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

DTYPE = {5121: "<u1", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def read_glb(path: Path) -> dict[str, np.ndarray]:
    """The first primitive's attributes and indices, parsed with struct and numpy only."""
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data)
    assert magic == b"glTF" and version == 2 and length == len(data)
    json_len, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20:20 + json_len])
    bin_at = 20 + json_len
    bin_len, _ = struct.unpack_from("<II", data, bin_at)
    blob = data[bin_at + 8:bin_at + 8 + bin_len]

    def accessor(i: int) -> np.ndarray:
        acc = doc["accessors"][i]
        view = doc["bufferViews"][acc["bufferView"]]
        dt, width = np.dtype(DTYPE[acc["componentType"]]), WIDTH[acc["type"]]
        stride = view.get("byteStride", dt.itemsize * width)
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        rows = np.frombuffer(blob, np.uint8, count=stride * (acc["count"] - 1) + dt.itemsize * width, offset=start)
        out = np.lib.stride_tricks.as_strided(rows, (acc["count"], dt.itemsize * width), (stride, 1))
        return out.copy().view(dt).reshape(acc["count"], width).astype(np.float64)

    prim = doc["meshes"][0]["primitives"][0]
    got = {name: accessor(i) for name, i in prim["attributes"].items()}
    got["indices"] = accessor(prim["indices"])[:, 0].astype(np.int64).reshape(-1, 3)
    return got


def check_tangents_follow_the_uvs(prim: dict[str, np.ndarray]) -> None:
    idx = prim["indices"]
    p, t = prim["POSITION"][idx], prim["TEXCOORD_0"][idx]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    ok = np.abs(det) > 1e-6 * np.abs(det).max()
    dpdu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2])[ok] / det[ok, None]
    dpdv = (e2 * d1[:, :1] - e1 * d2[:, :1])[ok] / det[ok, None]
    n = prim["NORMAL"][idx][ok]
    tan = prim["TANGENT"][idx][ok]
    np.testing.assert_allclose(np.linalg.norm(tan[..., :3], axis=-1), 1.0, atol=1e-5)
    du = dpdu[:, None, :] - np.einsum("fi,fci->fc", dpdu, n)[..., None] * n
    cos = np.einsum("fci,fci->fc", tan[..., :3], du / np.linalg.norm(du, axis=-1, keepdims=True))
    assert cos.min() > 0.5 and np.median(cos) > 0.99, (cos.min(), np.median(cos))
    hand = np.sign(np.einsum("fci,fi->fc", np.cross(n, dpdu[:, None, :]), dpdv))
    np.testing.assert_array_equal(tan[..., 3], -hand)  # glTF v runs down: B = cross(N, T) * w is -v


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("tangent-models")
    trimesh.creation.icosphere(subdivisions=2).export(root / "ico2.obj")
    trimesh.creation.capsule(height=1.0, radius=0.4, count=[16, 16]).export(root / "capsule.obj")
    return root


@pytest.mark.parametrize("model", ["ico2.obj", "capsule.obj"])
@pytest.mark.parametrize("method", ["spherical", "cylindrical", "box"])
def test_written_glb_tangents_follow_its_uvs(models, tmp_path, model, method):
    out = tmp_path / "out.glb"
    res = subprocess.run(
        [sys.executable, "-m", "texprep", "unwrap", str(models / model), "--method", method, "-o", str(out)],
        capture_output=True, text=True, timeout=120,
    )
    assert res.returncode == 0, res.stderr
    prim = read_glb(out)
    assert {"POSITION", "NORMAL", "TEXCOORD_0", "TANGENT"} <= set(prim)
    check_tangents_follow_the_uvs(prim)


def test_mirrored_file_uvs_give_both_handednesses(tmp_path):
    # u = |x|: the left half of the grid is textured mirrored, so its w must be the other sign
    x, y = np.meshgrid(np.linspace(-1, 1, 9), np.linspace(0, 1, 5))
    z = 0.1 * np.sin(2 * x) * np.cos(3 * y)
    g = np.arange(x.size).reshape(x.shape) + 1
    a, b, c, d = g[:-1, :-1].ravel(), g[:-1, 1:].ravel(), g[1:, :-1].ravel(), g[1:, 1:].ravel()
    lines = [f"v {p:.6f} {q:.6f} {r:.6f}" for p, q, r in zip(x.ravel(), y.ravel(), z.ravel(), strict=True)]
    lines += [f"vt {abs(p):.6f} {q:.6f}" for p, q in zip(x.ravel(), y.ravel(), strict=True)]
    lines += [f"f {i}/{i} {j}/{j} {k}/{k}" for tri in (zip(a, b, d, strict=True), zip(a, d, c, strict=True)) for i, j, k in tri]
    model = tmp_path / "mirrored.obj"
    model.write_text("\n".join(lines) + "\n")
    out = tmp_path / "mirrored.glb"
    res = subprocess.run(
        [sys.executable, "-m", "texprep", "unwrap", str(model), "--method", "as-is", "-o", str(out)],
        capture_output=True, text=True, timeout=120,
    )
    assert res.returncode == 0, res.stderr
    prim = read_glb(out)
    check_tangents_follow_the_uvs(prim)
    w, px = prim["TANGENT"][:, 3], prim["POSITION"][:, 0]
    assert set(w[px > 1e-6]) == {1.0} and set(w[px < -1e-6]) == {-1.0}
