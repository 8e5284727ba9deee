"""`texprep unwrap` end to end on real models: valid glb, tangents equal to the reference."""

import subprocess
import sys

import numpy as np
import pytest
from gltf_validator import problems, validate_many
from mikk_reference import compare, reference_corner_tangents

from texprep.geometry.unwrap import METHODS
from texprep.gltf import read_glb
from texprep.unwrap_job import unwrap_file
from texprep.uv_options import uv_options

MODELS = ["spot/spot_triangulated.obj", "suzanne.obj", "sphere.ply", "max-planck.obj", "gazebo.obj", "not_convex.obj"]


@pytest.fixture(scope="module")
def outputs(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("unwrap")
    rows = []
    for model in MODELS:
        for method in METHODS:
            glb = out / f"{model.replace('/', '_')}_{method}.glb"
            summary = unwrap_file(data_dir / "models" / model, glb, uv_options(method))
            rows.append((model, method, glb, summary))
    return rows


def test_every_glb_passes_the_khronos_validator(outputs):
    reports = validate_many([glb for _, _, glb, _ in outputs])
    bad = {str(glb): problems(rep) for (_, _, glb, _), rep in zip(outputs, reports, strict=True) if problems(rep)}
    assert bad == {}


def test_tangents_match_the_reference_mikktspace_for_every_method(outputs):
    for model, method, glb, _ in outputs:
        mesh = read_glb(glb)
        uv_gltf = np.column_stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]])
        ref, _ = reference_corner_tangents(mesh.positions, mesh.normals, uv_gltf, mesh.indices)
        # corners where MikkTSpace produced a direction at all (it returns 0 on float32 slivers)
        real = (np.abs(ref[..., 3]) > 0) & (np.linalg.norm(ref[..., :3], axis=-1) > 0.5)
        ours = mesh.tangents[mesh.indices]
        ref_gltf = ref.copy()
        # glTF's handedness is the opposite of MikkTSpace's on glTF uvs, except on its fallback
        # (1, 0, 0) for faces without UV area, which Blender also writes unflipped (docs/tangents.md)
        t = uv_gltf.astype(np.float32)[mesh.indices]
        e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        no_uv_area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] == 0
        fallback = np.all(ref[..., :3] == [1.0, 0.0, 0.0], axis=-1) & no_uv_area[:, None]
        ref_gltf[..., 3] *= np.where(fallback, 1.0, -1.0)
        stats = compare(ours[real], ref_gltf[real])
        assert stats["mean"] <= 0.1 and stats["p99"] <= 1.0 and stats["same_w"] >= 0.999, (model, method, stats)


def test_summary_and_geometry_are_consistent(outputs):
    for model, method, glb, s in outputs:
        mesh = read_glb(glb)
        assert s["triangles"] == mesh.n_faces and s["vertices"] == mesh.n_vertices, (model, method)
        assert 0 <= s["seam_vertices"] <= s["vertices"], (model, method)
        if model == "sphere.ply":  # a closed surface cannot be unwrapped without a seam
            assert s["seam_vertices"] > 0 and s["vertices"] > s["source_vertices"]
        assert np.all(np.isfinite(mesh.uvs)) and np.all(np.isfinite(mesh.tangents))
        assert s["line"].startswith(model.split("/")[-1]) and method in s["line"]


def test_same_input_gives_the_same_bytes(data_dir, tmp_path):
    model = data_dir / "models" / "suzanne.obj"
    for method in ("cylindrical", "xatlas"):
        a, b = tmp_path / f"a_{method}.glb", tmp_path / f"b_{method}.glb"
        unwrap_file(model, a, uv_options(method))
        unwrap_file(model, b, uv_options(method))
        assert a.read_bytes() == b.read_bytes(), method


def test_pack_material_is_embedded_and_valid(data_dir, tmp_path):
    glb = tmp_path / "spot.glb"
    s = unwrap_file(data_dir / "models/spot/spot_triangulated.obj", glb, uv_options("box"),
                    pack=data_dir / "textures" / "metal_plate")
    assert s["material"] == "metal_plate"
    (rep,) = validate_many([glb])
    assert problems(rep) == []
    import pygltflib

    g = pygltflib.GLTF2().load(str(glb))
    mat = g.materials[0]
    assert mat.occlusionTexture.index == mat.pbrMetallicRoughness.metallicRoughnessTexture.index
    assert mat.normalTexture is not None


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("empty.obj", "# nothing\n", "empty"),
        ("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "finite"),
        ("model.xyz", "1 2 3\n", "format"),
    ],
)
def test_bad_models_are_one_line_exit_2_and_write_nothing(tmp_path, name, content, message):
    src = tmp_path / name
    src.write_text(content)
    out = tmp_path / "out" / "x.glb"
    res = subprocess.run([sys.executable, "-m", "texprep", "unwrap", str(src), "-o", str(out)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and name in lines[0] and message in lines[0].lower() and "Traceback" not in res.stderr
    assert not out.exists() and not out.parent.exists()


def test_auto_method_picks_the_lowest_l2_and_report_prints_headlines(data_dir, tmp_path):
    from texprep.metrics.distortion import measure_layout

    model = data_dir / "models" / "suzanne.obj"
    s = unwrap_file(model, tmp_path / "auto.glb", uv_options("auto"))
    auto = s["uv_stats"]["auto"]
    assert s["method"] == auto["chosen"] == min(auto["values"], key=auto["values"].get)
    assert set(auto["values"]) == set(METHODS) and "auto -> " in s["line"]
    # the summary measures the float32 glb, auto the float64 layout (docs/unwrap.md)
    assert s["metrics"]["l2_stretch"] == pytest.approx(auto["values"][s["method"]], rel=1e-6)
    from texprep.geometry.io import load_mesh
    from texprep.geometry.unwrap import project

    mesh = load_mesh(model)
    l2 = {m: measure_layout(mesh, project(mesh, uv_options(m)))["l2_stretch"] for m in ("spherical", "box")}
    assert auto["values"]["spherical"] == pytest.approx(l2["spherical"]) and auto["values"]["box"] == pytest.approx(l2["box"])
    res = subprocess.run([sys.executable, "-m", "texprep", "unwrap", str(model), "-m", "cylindrical", "--report",
                          "-o", str(tmp_path / "c.glb")], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    out = res.stdout.splitlines()
    assert len(out) == 2 and out[0].startswith("suzanne.obj (968 tris) -> c.glb") and out[1].startswith("L2 ")
    for key in ("Linf", "mean K", "flips", "charts", "seam length"):
        assert key in out[1]


def test_non_square_pack_keeps_texels_square(data_dir, tmp_path):
    from texprep.geometry.io import load_mesh
    from texprep.geometry.unwrap import project
    from texprep.metrics.distortion import measure_layout

    model = data_dir / "models" / "max-planck.obj"
    s = unwrap_file(model, tmp_path / "wood.glb", uv_options("box"),
                    pack=data_dir / "textures" / "wood_cabinet_worn_long")
    assert s["texel_aspect"] == 2.0  # the pack is 1024 x 512
    mesh = load_mesh(model)
    square = project(mesh, uv_options("box"))
    wide = project(mesh, uv_options("box", texel_aspect=2.0))
    np.testing.assert_allclose(wide.uv[:, 1], 2.0 * square.uv[:, 1])
    np.testing.assert_allclose(wide.uv[:, 0], square.uv[:, 0])
    # measured in texels, the stretched v is no distortion at all: the same numbers as square
    plain = measure_layout(mesh, square)
    assert s["metrics"]["l2_stretch"] == pytest.approx(plain["l2_stretch"], rel=1e-6)  # float32 glb
    assert s["metrics"]["angle"]["mean"] == pytest.approx(plain["angle"]["mean"], rel=1e-6)
    assert measure_layout(mesh, wide)["angle"]["mean"] > plain["angle"]["mean"] + 0.1  # uncorrected: skewed
