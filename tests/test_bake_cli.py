"""`texprep bake` as a user runs it: every shared pack, texture formats, the recipe, bad input."""

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gltf_validator import problems, validate_many

import texprep
from texprep import registry
from texprep.bake_job import bake_file
from texprep.context import RunContext
from texprep.ingest import imageio

REPO = Path(__file__).resolve().parents[1]
SMALL = {"max_faces": 20000}  # auto, capped: each bake takes well under a second


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "texprep", "bake", *map(str, args)], capture_output=True,
                          text=True, timeout=600, cwd=cwd)


def _glb_json(path):
    raw = Path(path).read_bytes()
    (length,) = struct.unpack_from("<I", raw, 12)
    return json.loads(raw[20 : 20 + length])


def _packs(data_dir):
    return sorted(p for p in (data_dir / "textures").iterdir() if p.is_dir())


def test_every_shared_pack_bakes_onto_the_sphere_and_the_bust(data_dir, tmp_path):
    bust = tmp_path / "bust.obj"
    mesh = registry.run([registry.make("load", sample="bust")], None, RunContext()).mesh
    bust.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in mesh.positions)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.indices))
    rows = []
    for model, method in ((data_dir / "models/sphere.ply", "spherical"), (bust, "xatlas")):
        for pack in _packs(data_dir):
            glb = tmp_path / f"{model.stem}_{pack.name}.glb"
            rows.append((glb, bake_file(model, glb, pack=pack, method=method, subdivide=SMALL)))
    assert len(rows) == 2 * len(_packs(data_dir)) >= 10
    for glb, s in rows:
        assert s["triangles"] <= 20000 and s["triangles"] == s["faces_before"] * 4 ** s["level"]
        if s["displacement"] is None:
            assert any("no displacement map" in w for w in s["warnings"]), glb
        else:
            assert s["bake_error"]["rms"] <= s["bake_error"]["max"] <= 2 * s["bake_error"]["amplitude"], glb
    reports = validate_many([glb for glb, _ in rows])
    assert {str(g): problems(r) for (g, _), r in zip(rows, reports, strict=True) if problems(r)} == {}


@pytest.mark.parametrize("fmt, mime", [("webp", "image/webp"), ("jpeg", "image/jpeg"), ("png", "image/png")])
def test_texture_format_and_max_texture(data_dir, tmp_path, fmt, mime):
    glb = tmp_path / f"s_{fmt}.glb"
    s = bake_file(data_dir / "models/sphere.ply", glb, pack=data_dir / "textures/wood_cabinet_worn_long",
                  method="spherical", subdivide={"level": 1}, max_texture=256, texture_format=fmt)
    doc = _glb_json(glb)
    assert {im["mimeType"] for im in doc["images"]} == {mime}
    assert ("EXT_texture_webp" in doc.get("extensionsRequired", ())) == (fmt == "webp")
    mat = doc["materials"][0]
    assert {"baseColorTexture", "metallicRoughnessTexture"} <= set(mat["pbrMetallicRoughness"])
    assert {"normalTexture", "occlusionTexture"} <= set(mat)
    (report,) = validate_many([glb])
    assert problems(report) == []
    sizes = {(i["image"]["width"], i["image"]["height"]) for i in report["info"]["resources"] if i.get("image")}
    assert {max(wh) for wh in sizes} == {256}  # longest side at --max-texture
    assert {w / h for w, h in sizes} == {2.0}  # the pack is twice as wide as tall: aspect kept
    assert s["bytes"] == glb.stat().st_size


def test_the_api_returns_a_baked_asset(data_dir):
    mesh = texprep.load_mesh(data_dir / "models/sphere.ply")
    asset = texprep.bake(mesh, data_dir / "textures/metal_plate", method="spherical", level=2, scheme="loop")
    assert asset.mesh.n_faces == 1280 * 16 and asset.mesh.tangents is not None
    assert asset.bake.error["rms"] > 0 and asset.bake.displacement["bit_depth"] == 16
    r = np.linalg.norm(asset.mesh.positions, axis=1)
    amp = asset.bake.error["amplitude"]
    assert 0.9 - amp < r.min() < r.max() < 1.0 + amp  # the unit sphere, smoothed and displaced


def test_cli_summary_line_and_json(data_dir, tmp_path):
    out = tmp_path / "mp.glb"
    res = _cli(data_dir / "models/sphere.ply", "--pack", data_dir / "textures/metal_plate", "--method", "spherical",
               "--subdivide", "auto", "--max-faces", "30000", "-o", out, "--json")
    assert res.returncode == 0, res.stderr
    s = json.loads(res.stdout)
    assert s["level"] == 2 and s["subdivide"]["auto"]["capped_by_max_faces"]  # 1280 x 16 <= 30000 < x 64
    assert s["bake_error"]["rms"] > 0 and "bake error RMS" in s["line"] and out.is_file()
    assert "Examples:" in _cli("--help").stdout


def test_the_recipe_runs(data_dir, tmp_path):
    out = tmp_path / "recipe"
    res = subprocess.run([sys.executable, "-m", "texprep", "run", str(REPO / "pipelines/bake.toml"), "-o", str(out),
                          "--set", f'inputs.model="{data_dir}/models/sphere.ply"',
                          "--set", f'inputs.pack="{data_dir}/textures/metal_plate*/"',
                          "--set", "stage.4.max_faces=20000"], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    glbs = sorted(out.glob("*.glb"))
    assert [g.name for g in glbs] == ["sphere_metal_plate.glb", "sphere_metal_plate_02.glb"]
    assert all(problems(r) == [] for r in validate_many(glbs))
    assert _glb_json(glbs[0])["meshes"][0]["primitives"][0]["attributes"].keys() >= {"NORMAL", "TANGENT"}
    assert "KHR_mesh_quantization" in _glb_json(glbs[0])["extensionsRequired"]  # the recipe's export quantizes


def _pack_with_height(data_dir, tmp_path, pixels, name="odd"):
    """A raw pack: the denim maps (from TEXPREP_DATA) plus a float EXR height map with the given values."""
    pack = tmp_path / name
    pack.mkdir()
    for src in (data_dir / "textures/denim_fabric").iterdir():
        if "disp" not in src.name:
            (pack / src.name.replace("denim_fabric", name)).write_bytes(src.read_bytes())
    imageio.write(pack / f"{name}_disp_1k.exr", pixels.astype(np.float32))
    return pack


@pytest.mark.parametrize("args, message", [
    (["--max-faces", "100"], "more than --max-faces 100"),
    (["--subdivide", "3", "--max-faces", "5000"], "--subdivide 3 makes 81,920 faces"),
    (["--subdivide", "12"], "over the limit"),
    (["--subdivide", "two"], "--subdivide takes auto or a whole number"),
    (["--midlevel", "1.5"], "--midlevel must be a number in [0, 1]"),
    (["--texture-format", "gif"], "--texture-format must be one of"),
])
def test_bad_options_are_one_line_exit_2_nothing_written(data_dir, tmp_path, args, message):
    out = tmp_path / "x.glb"
    res = _cli(data_dir / "models/sphere.ply", "--pack", data_dir / "textures/metal_plate", *args, "-o", out)
    assert res.returncode == 2 and message in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("bad, message", [("nan", "NaN or infinite heights"), ("range", "must lie in [0, 1]")])
def test_bad_heights_are_refused(data_dir, tmp_path, bad, message):
    h = np.full((64, 64, 1), 0.5)
    if bad == "nan":
        h[3, 4] = np.nan
    else:
        h[5, 5] = 3.0
    pack = _pack_with_height(data_dir, tmp_path, h)
    out = tmp_path / "out" / "x.glb"
    res = _cli(data_dir / "models/sphere.ply", "--pack", pack, "-o", out)
    assert res.returncode == 2 and message in res.stderr, res.stderr
    assert f"{pack / 'odd_disp_1k.exr'}: displacement" in res.stderr  # the user's file, not the cached copy
    assert len(res.stderr.strip().splitlines()) == 1 and not out.exists()


def test_missing_and_8bit_displacement_are_said(data_dir, tmp_path):
    res = _cli(data_dir / "models/sphere.ply", "--pack", data_dir / "textures/metal_plate_02", "-o", tmp_path / "a.glb")
    assert res.returncode == 0 and "no displacement map: baked without displacing" in res.stdout
    res = _cli(data_dir / "models/sphere.ply", "--pack", data_dir / "textures/Chainmail004_1K", "--max-faces", "20000",
               "-o", tmp_path / "b.glb")
    assert res.returncode == 0 and "8-bit: expect banding" in res.stdout, res.stdout + res.stderr


def test_a_textured_glb_keeps_its_own_material(data_dir, tmp_path):
    out = tmp_path / "box.glb"
    src = data_dir / "gltf-reference/BoxTextured.glb"
    s = bake_file(src, out, method="as-is", subdivide={"level": 2})
    doc = _glb_json(out)
    assert doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"] == 0
    assert s["triangles"] == 16 * s["faces_before"] and s["displacement"] is None
    assert any("no displacement map" in w for w in s["warnings"])
    assert problems(validate_many([out])[0]) == []


def test_the_demo_bake_writes_a_valid_displaced_bust(tmp_path):
    from texprep.bake_job import DEMO_BAKE_FACES, demo_bake
    from texprep.ingest import ingest_pack
    from texprep.samples.packs import write_sample_pack

    write_sample_pack(tmp_path / "raw", normal="dx")
    ingest_pack(tmp_path / "raw", tmp_path / "sample-pack", tile_size_m=0.25)
    row = demo_bake(tmp_path, tmp_path / "shown", lambda _m: None)
    glb = tmp_path / "glb" / "bust_baked.glb"
    assert row["glb"] == str(tmp_path / "shown" / "glb" / "bust_baked.glb") and row["bytes"] == glb.stat().st_size
    assert DEMO_BAKE_FACES / 4 < row["triangles"] <= DEMO_BAKE_FACES and 0 < row["bake_rms_fraction"] < 1
    assert problems(validate_many([glb])[0]) == []
