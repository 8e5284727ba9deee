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
    (["--elevation", "95"], "--elevation lie in [-90, 90]"),
    (["--distance", "0.5"], "--distance must exceed 1"),
    (["--light-dir", "1,x,0"], "--light-dir must be three numbers"),
    (["--light-dir", "0,0,0"], "not all 0"),
    (["--light-intensity", "-1"], "--light-intensity must be a number >= 0"),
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


@pytest.mark.slow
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


def test_orbit_flags_place_the_camera(data_dir, tmp_path):
    # --azimuth/--elevation are the named views' numbers: 180, 0 is "back"; --distance moves away
    box = data_dir / "gltf-reference" / "BoxTextured.glb"
    runner = CliRunner()
    shots = {}
    for name, args in {"back": ["--view", "back"], "orbit": ["--azimuth", "180", "--elevation", "0"],
                       "far": ["--view", "back", "--distance", "6"]}.items():
        res = runner.invoke(app, ["render", str(box), "--mode", "normals", "--size", "96", "-o", str(tmp_path / f"{name}.png"),
                                  "--json", *args])
        assert res.exit_code == 0, res.output
        shots[name] = (np.asarray(Image.open(tmp_path / f"{name}.png")), json.loads(res.stdout)["camera"])
    assert np.array_equal(shots["back"][0], shots["orbit"][0])
    assert shots["orbit"][1]["azimuth"] == 180.0 and shots["far"][1]["distance"] == 6.0
    grey = np.array([128, 128, 128])
    near, far = ((np.abs(img.astype(int) - grey).max(axis=2) > 12).mean() for img in (shots["back"][0], shots["far"][0]))
    assert far < 0.6 * near  # the box covers less of the frame from further away


def test_light_flags_move_the_sun(data_dir, tmp_path):
    # three-quarter view of a box: its +z face is on the left of the frame, +x on the right;
    # a sun travelling along -x lights the right face, one along -z the left face
    box = data_dir / "gltf-reference" / "BoxTextured.glb"
    runner = CliRunner()
    halves = {}
    for name, d in {"from_x": "-1,0,0", "from_z": "0,0,-1"}.items():
        out = tmp_path / f"{name}.png"
        res = runner.invoke(app, ["render", str(box), "--size", "96", "-o", str(out), f"--light-dir={d}",
                                  "--light-intensity", "6"])
        assert res.exit_code == 0, res.output
        img = np.asarray(Image.open(out)).astype(float).mean(axis=2)[30:66]
        halves[name] = img[:, 20:44].mean(), img[:, 52:76].mean()  # left face, right face
    assert halves["from_x"][1] - halves["from_z"][1] > 20 and halves["from_z"][0] - halves["from_x"][0] > 20
