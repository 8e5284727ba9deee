"""Unwrap: the measured mesh is the written one, materials kept or dropped with a reason, projection axes."""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from texprep.geometry import projection as P
from texprep.geometry.io import load_mesh
from texprep.geometry.unwrap import METHOD_CHOICES, UnwrapOptions, canonical_method, project
from texprep.gltf import read_glb
from texprep.metrics.charts import seam_vertex_count
from texprep.metrics.distortion import measure, measure_layout
from texprep.types import Mesh
from texprep.unwrap_job import WARN_FLIPPED, WARN_L2, unwrap_file

CROWBAR = Path("models/polyhaven/crowbar_01/crowbar_01_1k.gltf")
DROPPED = "material of crowbar_01_1k.gltf dropped: its textures need the file's own UVs; use --method as-is to keep it"


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "texprep", *map(str, args)], capture_output=True, text=True, timeout=300)


def glb_json(path: Path) -> dict:
    raw = path.read_bytes()
    size = struct.unpack_from("<I", raw, 12)[0]
    return json.loads(raw[20 : 20 + size])


def glb_image(path: Path, index: int) -> bytes:
    raw = path.read_bytes()
    doc = glb_json(path)
    size = struct.unpack_from("<I", raw, 12)[0]
    start = 20 + size + 8  # the BIN chunk follows the JSON chunk
    view = doc["bufferViews"][doc["images"][index]["bufferView"]]
    return raw[start + view.get("byteOffset", 0) : start + view.get("byteOffset", 0) + view["byteLength"]]


# ---------------------------------------------------------------- measure what is written
def test_report_measures_the_float32_glb_not_the_float64_layout(data_dir, tmp_path):
    # far from the origin float32 rounding is large enough to change the numbers
    sphere = trimesh.load(data_dir / "models" / "sphere.ply", process=False)
    sphere.vertices = sphere.vertices * 0.01 + 3000.0
    model = tmp_path / "far_sphere.ply"
    sphere.export(model)
    out = tmp_path / "far.glb"
    s = unwrap_file(model, out, UnwrapOptions(method="spherical"))
    back = read_glb(out)
    assert s["metrics"] == measure(back)  # exactly the numbers of the file a user gets
    mesh = load_mesh(model)
    in_memory = measure_layout(mesh, project(mesh, UnwrapOptions(method="spherical")))
    assert in_memory["l2_stretch"] != s["metrics"]["l2_stretch"]  # the old way measured something else


# ---------------------------------------------------------------- one method vocabulary
def test_one_method_vocabulary_in_unwrap_and_report(data_dir, tmp_path):
    assert METHOD_CHOICES == ("spherical", "cylindrical", "box", "atlas", "xatlas", "as-is", "auto")
    assert [canonical_method(m) for m in ("Spherical", " file ", "asis", "AUTO")] == ["spherical", "as-is", "as-is", "auto"]
    model = data_dir / "gltf-reference" / "BoxTextured.glb"
    for method in ("as-is", "auto"):
        res = cli("unwrap", model, "-m", method, "-o", tmp_path / f"u_{method}.glb", "--json")
        assert res.returncode == 0, res.stderr
        assert json.loads(res.stdout)["requested_method"] == method
    res = cli("report", model, "--methods", "as-is,auto,box", "--no-figures", "--json", "-o", tmp_path / "rep")
    assert res.returncode == 0, res.stderr
    cells = {c["method"]: c for c in json.loads(res.stdout)["models"][0]["cells"]}
    assert set(cells) == {"as-is", "auto", "box"} and all(c["status"] == "ok" for c in cells.values())
    # the same one-line refusal, listing the same choices, from both commands
    bad_u = cli("unwrap", model, "-m", "planar", "-o", tmp_path / "x.glb")
    bad_r = cli("report", model, "--methods", "planar", "-o", tmp_path / "rep2")
    assert bad_u.returncode == bad_r.returncode == 2
    for res in (bad_u, bad_r):
        assert len(res.stderr.strip().splitlines()) == 1 and ", ".join(METHOD_CHOICES) in res.stderr
    no_uvs = cli("unwrap", data_dir / "models" / "sphere.ply", "-m", "as-is", "-o", tmp_path / "s.glb")
    assert no_uvs.returncode == 2 and "sphere.ply" in no_uvs.stderr and "no UVs" in no_uvs.stderr


# ---------------------------------------------------------------- the source material
def test_as_is_keeps_the_source_gltf_material_and_its_images(data_dir, tmp_path):
    from gltf_validator import problems, validate_many

    src = data_dir / CROWBAR
    out = tmp_path / "crowbar.glb"
    s = unwrap_file(src, out, UnwrapOptions(method="as-is"))
    assert s["material"] == "crowbar_01" and s["warnings"] == []
    doc = glb_json(out)
    (mat,) = doc["materials"]
    assert mat["doubleSided"] is True
    slots = {"baseColorTexture": "diff", "metallicRoughnessTexture": "arm", "normalTexture": "nor_gl"}
    for slot, suffix in slots.items():
        info = mat["pbrMetallicRoughness"].get(slot) or mat.get(slot)
        image = doc["textures"][info["index"]]["source"]
        source = (src.parent / "textures" / f"crowbar_01_{suffix}_1k.jpg").read_bytes()
        assert glb_image(out, image) == source, slot
    # the file's own UVs, as written
    back, mesh = read_glb(out), load_mesh(src)
    assert np.array_equal(np.unique(back.uvs.astype(np.float32), axis=0), np.unique(mesh.uvs.astype(np.float32), axis=0))
    # embedded images, a separate occlusion map, emissive and factors (DamagedHelmet)
    helmet = tmp_path / "helmet.glb"
    unwrap_file(data_dir / "gltf-reference" / "DamagedHelmet.glb", helmet, UnwrapOptions(method="as-is"))
    src_doc = glb_json(data_dir / "gltf-reference" / "DamagedHelmet.glb")
    (hm,) = glb_json(helmet)["materials"]
    want = src_doc["materials"][0]
    for key in ("normalTexture", "occlusionTexture", "emissiveTexture", "emissiveFactor"):
        assert (key in hm) == (key in want), key
    assert hm.get("emissiveFactor") == want.get("emissiveFactor")
    assert set(hm["pbrMetallicRoughness"]) == set(want["pbrMetallicRoughness"])
    reports = validate_many([out, helmet])
    assert [problems(r) for r in reports] == [[], []]


def test_a_projection_says_the_material_is_dropped_in_one_line(data_dir, tmp_path):
    out = tmp_path / "c.glb"
    res = cli("unwrap", data_dir / CROWBAR, "-m", "box", "-o", out)
    assert res.returncode == 0, res.stderr
    assert DROPPED in res.stdout.splitlines()
    assert "materials" not in glb_json(out)


def test_several_materials_are_dropped_with_a_reason(data_dir, tmp_path):
    truck = data_dir / "gltf-reference" / "CesiumMilkTruck.glb"
    n = len({p.get("material") for m in glb_json(truck)["meshes"] for p in m["primitives"]})
    s = unwrap_file(truck, tmp_path / "truck.glb", UnwrapOptions(method="box"))
    assert n > 1 and s["material"] is None
    assert s["warnings"] == [f"material of CesiumMilkTruck.glb dropped: its primitives use {n} materials and the .glb has one"]


def _crowbar_copy(data_dir: Path, tmp_path: Path, edit) -> Path:
    src = data_dir / CROWBAR
    folder = tmp_path / "crowbar"
    shutil.copytree(src.parent, folder)
    doc = json.loads(src.read_text())
    edit(doc)
    model = folder / src.name
    model.write_text(json.dumps(doc))
    return model


def test_material_images_must_resolve_inside_the_gltf_folder(data_dir, tmp_path):
    (tmp_path / "outside.jpg").write_bytes((data_dir / CROWBAR).parent.joinpath("textures/crowbar_01_diff_1k.jpg").read_bytes())

    def outside(doc):
        doc["images"][1]["uri"] = "../outside.jpg"

    def missing(doc):
        doc["images"][1]["uri"] = "textures/nope.jpg"

    for edit, text in ((outside, "points outside the glTF's folder"), (missing, "is missing")):
        model = _crowbar_copy(data_dir, tmp_path / edit.__name__, edit)
        out = tmp_path / f"{edit.__name__}.glb"
        res = cli("unwrap", model, "-m", "as-is", "-o", out)
        assert res.returncode == 2 and "Traceback" not in res.stderr
        line = res.stderr.strip()
        assert len(line.splitlines()) == 1 and text in line and model.name in line
        assert not out.exists()


def test_a_factor_only_material_survives_a_projection(data_dir, tmp_path):
    def plain_red(doc):
        doc["materials"][0] = {"name": "red", "pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1], "metallicFactor": 0.25}}

    model = _crowbar_copy(data_dir, tmp_path, plain_red)
    out = tmp_path / "red.glb"
    s = unwrap_file(model, out, UnwrapOptions(method="spherical"))
    (mat,) = glb_json(out)["materials"]
    assert s["material"] == "red" and mat["pbrMetallicRoughness"] == {"baseColorFactor": [1, 0, 0, 1], "metallicFactor": 0.25}


# ---------------------------------------------------------------- auto axis
def _revolved(profile: np.ndarray) -> trimesh.Trimesh:
    return trimesh.creation.revolve(profile, sections=64)


def _shapes() -> dict[str, trimesh.Trimesh]:
    t = np.linspace(0.0, np.pi, 40)
    vase = np.r_[[[0.0, -1.0]], np.c_[0.5 + 0.7 * np.sin(t) ** 2, 2.0 * t / np.pi - 1.0], [[0.0, 1.0]]]
    return {
        "squat cylinder": trimesh.creation.cylinder(radius=1.0, height=0.3, sections=64),
        "cylinder as tall as wide": trimesh.creation.cylinder(radius=1.0, height=2.0, sections=64),
        "vase": _revolved(vase),  # 2.4 wide, 2 tall
        "torus": trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=64, minor_sections=32),
    }


def test_auto_axis_is_the_axis_of_revolution_whatever_the_proportions_and_tilt():
    rng = np.random.default_rng(7)
    pca_missed = 0
    for name, shape in _shapes().items():
        upright = Mesh(shape.vertices, shape.faces)
        base = measure_layout(upright, P.cylindrical(upright))["l2_stretch"]
        for _ in range(3):
            rot = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
            true = rot @ [0.0, 0.0, 1.0]
            mesh = Mesh(shape.vertices @ rot.T + rng.normal(size=3), shape.faces)
            for lay in (P.cylindrical(mesh), P.spherical(mesh)):
                assert abs(np.dot(lay.stats["axis"], true)) > 1 - 1e-9, name
                # the centre lies on the axis, so the tilted map is as good as the upright one
                assert np.linalg.norm(np.cross(np.subtract(lay.stats["center"], mesh.positions.mean(axis=0)), true)) < 1e-9
            tilted = measure_layout(mesh, P.cylindrical(mesh))["l2_stretch"]
            assert tilted == pytest.approx(base, rel=0.02), name
            pos_t, idx_t = P._transposed(mesh)
            pca_missed += abs(P._principal_axis(pos_t, idx_t, P.face_cross_t(pos_t, idx_t)) @ true) < 0.9
    assert pca_missed >= 6  # these proportions defeat the principal axis


def test_spherical_keeps_a_sane_axis(data_dir):
    models = data_dir / "models"
    sphere = load_mesh(models / "sphere.ply")
    assert P.spherical(sphere).stats["axis"] == [0.0, 1.0, 0.0]  # no axis stands out: +Y
    assert P.revolution_axis(sphere) is None  # every normal meets the centre: no axis is found
    bust = load_mesh(models / "max-planck.obj")
    assert abs(P.spherical(bust).stats["axis"][1]) > 0.95  # not a solid of revolution: the long axis
    rot = Rotation.from_euler("xz", [40, 25], degrees=True).as_matrix()
    ball = Mesh(sphere.positions @ rot.T, sphere.indices)
    assert P.revolution_axis(ball) is None and P.spherical(ball).stats["axis"] == [0.0, 1.0, 0.0]


# ---------------------------------------------------------------- welding, charts and seams
def test_old_uvs_do_not_change_a_new_projection(data_dir):
    for name in (CROWBAR, Path("models/spot/spot_triangulated.obj")):
        mesh = load_mesh(data_dir / name)
        bare = Mesh(mesh.positions, mesh.indices, mesh.normals, name=mesh.name)
        for method in ("spherical", "cylindrical", "box"):
            a, b = project(mesh, UnwrapOptions(method=method)), project(bare, UnwrapOptions(method=method))
            assert np.array_equal(a.uv[a.indices], b.uv[b.indices]), (name, method)
            assert a.stats["seam_vertices"] == b.stats["seam_vertices"]
            m = measure(mesh.positions[a.vmapping], a.indices, a.uv)
            assert m["charts"] == measure(bare.positions[b.vmapping], b.indices, b.uv)["charts"]
    crowbar = load_mesh(data_dir / CROWBAR)
    sph = project(crowbar, UnwrapOptions(method="spherical"))
    assert measure(crowbar.positions[sph.vmapping], sph.indices, sph.uv)["charts"] == 1  # one piece, one chart
    # the file's hard normal edges are kept: every corner still has its own normal
    from texprep.geometry.layout import apply_layout

    out = apply_layout(crowbar, sph)
    assert np.array_equal(out.normals[out.indices], crowbar.normals[crowbar.indices])


def test_summary_charts_and_seams_have_one_definition(data_dir, tmp_path):
    for name, method in ((CROWBAR, "spherical"), (Path("models/suzanne.obj"), "box"), (CROWBAR, "as-is")):
        out = tmp_path / f"{name.stem}_{method}.glb"
        s = unwrap_file(data_dir / name, out, UnwrapOptions(method=method))
        back = read_glb(out)
        assert s["charts"] == s["metrics"]["charts"] == measure(back)["charts"]
        assert s["seam_vertices"] == s["uv_stats"]["seam_vertices"] == seam_vertex_count(back.positions, back.uvs, back.indices)


# ---------------------------------------------------------------- warnings
def test_extreme_flips_or_stretch_warn_in_the_summary_line(data_dir, tmp_path):
    seen = set()
    for name, method in (("sphere.ply", "spherical"), ("punctured-torus.obj", "spherical"),
                         ("igea.ply", "spherical"), ("max-planck.obj", "box")):
        s = unwrap_file(data_dir / "models" / name, tmp_path / f"{name}.glb", UnwrapOptions(method=method), tangents=False)
        m = s["metrics"]
        extreme = m["l2_stretch"] > WARN_L2 or m["flipped_faces"] > WARN_FLIPPED * m["faces"]
        assert ("warning:" in s["line"]) == extreme, name
        assert len(s["line"].splitlines()) == 1
        if extreme:
            assert "try --method box (L2 1.0" in s["line"]
        seen.add(extreme)
    assert seen == {True, False}


# ---------------------------------------------------------------- nothing to unwrap
def test_all_degenerate_faces_exit_2_for_every_method(tmp_path):
    model = tmp_path / "flat.obj"
    model.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n"
                     "f 1/1 2/2 3/3\nf 2/2 3/3 4/4\n")
    for method in METHOD_CHOICES:
        out = tmp_path / f"{method}.glb"
        res = cli("unwrap", model, "-m", method, "-o", out)
        assert res.returncode == 2, (method, res.stderr)
        line = res.stderr.strip()
        assert len(line.splitlines()) == 1 and "nothing to unwrap" in line and "flat.obj" in line, method
        assert not out.exists()
