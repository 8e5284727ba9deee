"""`texprep render`: PNGs of real models, --json with screen metrics, bad input exits 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from texprep.cli import app

runner = CliRunner()


def _run(*args, env_vars=None):
    import os

    env = {**os.environ, "XDG_CACHE_HOME": str(env_vars)} if env_vars else None
    return subprocess.run([sys.executable, "-m", "texprep", "render", *map(str, args)],
                          capture_output=True, text=True, env=env)


def test_help_has_an_example():
    res = runner.invoke(app, ["render", "--help"], terminal_width=120)
    assert res.exit_code == 0 and "texprep render" in res.output and "Example" in res.output


def test_render_a_real_glb_with_its_material(data_dir, tmp_path):
    out = tmp_path / "helmet.png"
    res = _run(data_dir / "gltf-reference" / "DamagedHelmet.glb", "--env", data_dir / "envmaps" / "venice_sunset_1k.hdr",
               "--size", 192, "-o", out, "--json", env_vars=tmp_path / "cache")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    img = np.asarray(Image.open(out))
    assert img.shape == (192, 192, 3)
    # the helmet is textured: many colours, and it is not the background (the corners)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 2000
    assert "llvmpipe" in doc["renderer"] or doc["renderer"]
    m = doc["screen_metrics"]
    assert m["pixels"] > 3000 and 1.0 <= m["l2_stretch"] < 3.0 and m["angle"]["mean"] >= 1.0


def test_checker_and_turntable(data_dir, tmp_path):
    out = tmp_path / "box.png"
    res = _run(data_dir / "gltf-reference" / "BoxTextured.glb", "--mode", "checker", "--size", 96,
               "--turntable", 3, "-o", out)
    assert res.returncode == 0, res.stderr
    frames = [np.asarray(Image.open(tmp_path / f"box_{i:03d}.png")) for i in range(3)]
    assert not (tmp_path / "box.png").exists()
    assert not np.array_equal(frames[0], frames[1])  # the camera moved
    anim = Image.open(tmp_path / "box.webp")
    assert anim.n_frames == 3 and anim.size == (96, 96)


def _obj_without_uvs(path):
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    return path


@pytest.mark.parametrize("args, words", [
    (["--view", "sideways"], "unknown view 'sideways'"),
    (["--mode", "glossy"], "unknown mode 'glossy'"),
    (["--size", "0"], "--size must"),
    (["--size", "100000"], "--size must"),
    (["--mode", "checker"], "no UVs"),
    (["--env", "MISSING"], "no such environment"),
    (["--env", "BROKEN"], "broken.hdr"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, args, words):
    model = _obj_without_uvs(tmp_path / "tri.obj")
    (tmp_path / "broken.hdr").write_bytes(b"#?RADIANCE\ngarbage")
    args = [str(tmp_path / "missing.hdr") if a == "MISSING" else str(tmp_path / "broken.hdr") if a == "BROKEN" else a
            for a in args]
    out = tmp_path / "out.png"
    res = _run(model, "-o", out, *args)
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and words in lines[0], res.stderr
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".texprep-")]


def test_an_existing_png_needs_overwrite_and_an_input_is_never_replaced(tmp_path):
    model = tmp_path / "tri.obj"
    model.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    out = tmp_path / "mine.png"
    out.write_bytes(b"user data")
    res = _run(model, "--mode", "normals", "--size", 32, "-o", out)
    assert res.returncode == 2 and "--overwrite" in res.stderr
    assert out.read_bytes() == b"user data"
    assert _run(model, "--mode", "normals", "--size", 32, "-o", out, "--overwrite").returncode == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    res = _run(model, "--mode", "normals", "-o", tmp_path / "tri.png", "--env", model)
    assert res.returncode == 0  # the env is only read for pbr


def test_no_egl_is_one_line_saying_what_to_install(tmp_path):
    import os

    model = tmp_path / "tri.obj"
    model.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    env = {**os.environ, "__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "no-vendor.json")}  # glvnd finds no driver
    res = subprocess.run([sys.executable, "-m", "texprep", "render", str(model), "--mode", "normals", "-o",
                          str(tmp_path / "out.png")], capture_output=True, text=True, env=env)
    assert res.returncode == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "EGL" in lines[0] and "install" in lines[0]
    assert not (tmp_path / "out.png").exists()


def test_a_gltf_material_is_packed_into_arm_and_keeps_its_emissive(data_dir, tmp_path):
    from texprep.render.job import load_asset
    from texprep.render.scene import _map_pixels, _material_maps

    asset = load_asset(data_dir / "gltf-reference" / "DamagedHelmet.glb", tmp_path)
    maps = _material_maps(asset.material)
    assert set(maps) == {"albedo_map", "normal_map", "arm_map", "emissive_map"}
    arm = maps["arm_map"][0]
    mr = _map_pixels(asset.material.get("metallic_roughness"))
    occ = _map_pixels(asset.material.get("occlusion"))
    assert np.array_equal(arm[..., 1:3], mr[..., 1:3])  # G roughness, B metalness as glTF has them
    assert np.array_equal(arm[..., 0], occ[..., 0])  # R = the occlusion map
    assert maps["emissive_map"][1] and maps["albedo_map"][1] and not maps["arm_map"][1]  # sRGB flags
