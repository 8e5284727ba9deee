"""The bake's quantized glb (KHR_mesh_quantization): within its bounds, and readable by texprep itself."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from gltf_validator import problems, validate_many

from texprep.bake_job import bake_file
from texprep.gltf import quantize as qz
from texprep.gltf import read_glb
from texprep.gltf.read import read_document


def _angles(a, b):
    cos = (a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


@pytest.fixture(scope="module")
def pair(data_dir, tmp_path_factory):
    """The sphere, spherical tile-space UVs (outside [0, 1]), metal_plate: quantized and float."""
    tmp = tmp_path_factory.mktemp("bake-q")
    out = {}
    for q in (True, False):
        glb = tmp / f"sphere_{'q' if q else 'f'}.glb"
        out[q] = (glb, bake_file(data_dir / "models/sphere.ply", glb, pack=data_dir / "textures/metal_plate",
                                 method="spherical", subdivide={"level": 1}, quantize=q))
    return out


def test_quantized_bake_validates_and_is_smaller(pair):
    reports = validate_many([pair[True][0], pair[False][0]])
    assert [problems(r) for r in reports] == [[], []]
    assert all(r["issues"]["numWarnings"] == 0 for r in reports)
    doc, _ = read_document(pair[True][0])
    assert "KHR_mesh_quantization" in doc["extensionsRequired"]
    assert "KHR_texture_transform" in doc["extensionsRequired"]  # the sphere's UVs leave [0, 1]
    geometry = sum(v["byteLength"] for v in doc["bufferViews"] if "target" in v)
    fdoc, _ = read_document(pair[False][0])
    fgeometry = sum(v["byteLength"] for v in fdoc["bufferViews"] if "target" in v)
    assert geometry < 0.6 * fgeometry  # 20-24 of 48 bytes a vertex, indices unchanged
    assert pair[True][1]["bytes"] < pair[False][1]["bytes"]


def test_the_bake_round_trips_through_our_reader_within_the_bounds(pair):
    q, f = read_glb(pair[True][0]), read_glb(pair[False][0])
    stats = pair[True][1]["quantization"]
    assert pair[False][1]["quantization"] is None
    assert np.array_equal(q.indices, f.indices)
    size = float((f.positions.max(0) - f.positions.min(0)).max())
    pos = np.linalg.norm(q.positions - f.positions, axis=1).max() / size
    assert 0 < pos <= qz.POSITION_BOUND * (1 + 1e-6)
    assert pos == pytest.approx(stats["position_fraction"], rel=0.02)
    assert f.uvs.min() < 0 or f.uvs.max() > 1  # tile space: the transform is exercised
    w, h = stats["texture_size"]
    texels = (np.abs(q.uvs - f.uvs) * [w, h]).max()
    assert stats["texcoord"] == "unsigned short" and texels <= qz.UV_BOUND_TEXELS
    assert texels == pytest.approx(stats["uv_max_texels"], rel=0.05, abs=1e-4)
    assert _angles(q.normals, f.normals).max() <= qz.NORMAL_BOUND_DEG
    assert _angles(q.tangents[:, :3], f.tangents[:, :3]).max() <= qz.NORMAL_BOUND_DEG
    assert np.array_equal(q.tangents[:, 3], f.tangents[:, 3])


def test_unwrap_as_is_keeps_the_material_of_a_quantized_bake(pair, tmp_path):
    out = tmp_path / "again.glb"
    proc = subprocess.run([sys.executable, "-m", "texprep", "unwrap", str(pair[True][0]), "--method", "as-is",
                           "-o", str(out), "--json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    doc, _ = read_document(out)
    assert doc["materials"][0]["name"] == "metal_plate" and "normalTexture" in doc["materials"][0]
    again, f = read_glb(out), read_glb(pair[False][0])
    # the unwrap writes float UVs with the transform applied: they equal the float bake's within the bound
    w, h = pair[True][1]["quantization"]["texture_size"]
    assert abs(again.uvs.min(0) - f.uvs.min(0)).max() * max(w, h) <= qz.UV_BOUND_TEXELS
    assert abs(again.uvs.max(0) - f.uvs.max(0)).max() * max(w, h) <= qz.UV_BOUND_TEXELS
    assert validate_many([out])[0]["issues"]["numErrors"] == 0
    summary = json.loads(proc.stdout)
    assert summary["method"] == "as-is"


def test_the_renderer_draws_the_quantized_bake_like_the_float_one(pair, tmp_path):
    from PIL import Image

    from texprep.render.job import render_file
    from texprep.render.scene import RenderOptions

    imgs = {}
    for q in (True, False):
        png = tmp_path / f"{q}.png"
        render_file(pair[q][0], png, RenderOptions(mode="checker", size=128))
        imgs[q] = np.asarray(Image.open(png), np.float64)
    diff = np.abs(imgs[True] - imgs[False])
    # a checker reads the UVs directly: had the texture transform been lost, most pixels would differ
    assert imgs[False].std() > 20 and diff.mean() < 1.0 and (diff.max(axis=-1) > 64).mean() < 0.01


@pytest.mark.parametrize("flag, component", [("--quantize", 5122), ("--no-quantize", 5126)])
def test_the_cli_flag_decides_the_position_type(data_dir, tmp_path, flag, component):
    out = tmp_path / "s.glb"
    proc = subprocess.run([sys.executable, "-m", "texprep", "bake", str(data_dir / "models/sphere.ply"), "--pack",
                           str(data_dir / "textures/metal_plate"), "--method", "spherical", "--subdivide", "0",
                           flag, "-o", str(out), "--json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    doc, _ = read_document(out)
    pos = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    assert pos["componentType"] == component
    assert (json.loads(proc.stdout)["quantization"] is None) == (flag == "--no-quantize")
