"""KHR_mesh_quantization in the glb writer: validator-clean, read back within the documented bounds."""

from __future__ import annotations

import numpy as np
import pytest
from gltf_validator import assert_valid, validate_many
from test_gltf import glb_json, grid_mesh, pack, sphere_mesh  # noqa: F401 (pack is a fixture)

from texprep import registry
from texprep.errors import InputError
from texprep.gltf import gather, read_glb, write_glb, write_model
from texprep.gltf import quantize as qz
from texprep.gltf.read import texture_transform
from texprep.types import Asset


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = (a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


@pytest.fixture
def tiled(pack):  # noqa: F811
    """A sphere off the origin whose UVs span several tiles, some negative (tile space)."""
    mesh = sphere_mesh(4)
    mesh = mesh.replace(positions=mesh.positions * [1.0, 0.4, 2.0] + [3.0, -7.0, 0.5],
                        uvs=mesh.uvs * 3.0 - [1.5, 2.0])
    return Asset(mesh, pack)


def test_quantized_textured_glb_validates_with_no_warnings(tmp_path, tiled):
    out = write_glb(tiled, tmp_path / "q.glb", quantize=True)
    assert_valid(out)
    doc = glb_json(out)
    assert set(doc["extensionsRequired"]) == {"KHR_mesh_quantization", "KHR_texture_transform"}
    acc = {k: doc["accessors"][i] for k, i in doc["meshes"][0]["primitives"][0]["attributes"].items()}
    assert (acc["POSITION"]["componentType"], acc["POSITION"].get("normalized", False)) == (5122, False)
    assert (acc["NORMAL"]["componentType"], acc["NORMAL"]["normalized"]) == (5120, True)
    assert (acc["TANGENT"]["componentType"], acc["TANGENT"]["normalized"]) == (5120, True)
    assert (acc["TEXCOORD_0"]["componentType"], acc["TEXCOORD_0"]["normalized"]) == (5123, True)
    strides = {k: doc["bufferViews"][a["bufferView"]].get("byteStride") for k, a in acc.items()}
    assert strides == {"POSITION": 8, "NORMAL": 4, "TANGENT": None, "TEXCOORD_0": None}
    mat = doc["materials"][0]
    infos = [mat["pbrMetallicRoughness"]["baseColorTexture"], mat["pbrMetallicRoughness"]["metallicRoughnessTexture"],
             mat["normalTexture"], mat["occlusionTexture"]]
    transforms = [i["extensions"]["KHR_texture_transform"] for i in infos]
    assert all(t == transforms[0] for t in transforms)


def test_quantized_round_trip_stays_within_the_bounds(tmp_path, tiled):
    model = gather(tiled, quantize=True)
    out = write_model(model, tmp_path / "q.glb")
    back, mesh = read_glb(out), tiled.mesh
    stats = model.stats["quantization"]
    size = float((mesh.positions.max(0) - mesh.positions.min(0)).max())
    pos_err = np.linalg.norm(back.positions - mesh.positions, axis=1).max()
    assert 0 < pos_err <= qz.POSITION_BOUND * size * (1 + 1e-6)
    assert pos_err == pytest.approx(stats["position_max"], rel=1e-3, abs=1e-7)
    assert stats["position_fraction"] == pytest.approx(stats["position_max"] / size)
    w, h = tiled.material.resolution
    uv_texels = (np.abs(back.uvs - mesh.uvs) * [w, h]).max()
    assert uv_texels <= qz.UV_BOUND_TEXELS
    assert uv_texels == pytest.approx(stats["uv_max_texels"], rel=0.05, abs=1e-4)
    n_err = _angles(back.normals, mesh.normals).max()
    t_err = _angles(back.tangents[:, :3], mesh.tangents[:, :3]).max()
    assert max(n_err, t_err) <= qz.NORMAL_BOUND_DEG
    assert n_err == pytest.approx(stats["normal_max_deg"], abs=1e-3)
    assert np.array_equal(np.sign(back.tangents[:, 3]), np.sign(mesh.tangents[:, 3]))
    assert np.array_equal(back.indices, mesh.indices)
    assert np.allclose(np.linalg.norm(back.normals, axis=1), 1.0)
    assert out.stat().st_size < write_glb(tiled, tmp_path / "f.glb").stat().st_size


def test_unit_bytes_bound_holds_for_every_direction():
    v = _unit(np.random.default_rng(3).normal(size=(200_000, 3)))
    data, angle = qz.unit_bytes(v, pad=True)
    assert data.shape == (len(v), 4) and not data[:, 3].any()
    assert 0.2 < angle <= qz.NORMAL_BOUND_DEG
    assert angle == pytest.approx(_angles(v, data[:, :3].astype(float)).max())


def test_position_grid_is_uniform_and_centred():
    p = np.random.default_rng(5).uniform([-1, 10, 0], [3, 11, 0.1], size=(5000, 3))
    q = qz.positions(p)
    assert q.extent == pytest.approx(4.0, rel=1e-3)
    assert np.abs(q.data[:, :3]).max() == qz.SHORT_MAX  # the long axis uses the whole range
    assert q.max_error <= qz.POSITION_BOUND * q.extent
    assert np.allclose(q.data[:, :3] * q.step + q.translation, p, atol=q.step)


def test_uvs_too_wide_for_16_bits_stay_float(tmp_path, pack):  # noqa: F811
    mesh = grid_mesh(20)
    wide = Asset(mesh.replace(uvs=mesh.uvs * 2000.0), pack)  # 8,000 tiles x 64 texels
    model = gather(wide, quantize=True)
    stats = model.stats["quantization"]
    assert stats["texcoord"].startswith("float") and stats["uv_max_texels"] > qz.UV_BOUND_TEXELS
    out = write_model(model, tmp_path / "wide.glb")
    doc = glb_json(out)
    uv = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]]
    assert uv["componentType"] == 5126 and "KHR_texture_transform" not in doc.get("extensionsUsed", [])
    assert np.allclose(read_glb(out).uvs, wide.mesh.uvs, atol=1e-3)


def test_no_material_quantizes_geometry_and_keeps_float_uvs(tmp_path):
    mesh = sphere_mesh(3)
    out = write_glb(Asset(mesh), tmp_path / "bare.glb", quantize=True)
    doc = glb_json(out)
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    assert doc["accessors"][attrs["POSITION"]]["componentType"] == 5122
    assert doc["accessors"][attrs["TEXCOORD_0"]]["componentType"] == 5126
    assert doc["extensionsRequired"] == ["KHR_mesh_quantization"]
    [report] = validate_many([out])
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0
    assert np.allclose(read_glb(out).uvs, mesh.uvs, atol=1e-6)


def test_quantized_output_is_deterministic(tmp_path, tiled):
    a = write_glb(tiled, tmp_path / "a.glb", quantize=True).read_bytes()
    b = write_glb(tiled, tmp_path / "b.glb", quantize=True).read_bytes()
    assert a == b


def test_reader_applies_one_shared_texture_transform_only():
    doc = {"materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "extensions": {
        "KHR_texture_transform": {"offset": [2.0, -1.0], "scale": [4.0, 0.5], "rotation": np.pi / 2}}}}},
        {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "extensions": {
            "KHR_texture_transform": {"offset": [2.0, 0.0]}}}}, "normalTexture": {"index": 0}}]}
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    moved = texture_transform(doc, 0, None).apply(uv)
    # spec: uv' = T R S uv, R = [[cos, sin], [-sin, cos]]: (1, 0) -> scale (4, 0) -> rotate (0, -4)
    assert np.allclose(moved, [[2.0, -1.0], [2.0, -5.0], [2.5, -1.0]])
    assert np.array_equal(texture_transform(doc, 1, None).apply(uv), uv)  # two different: as stored


def test_export_stage_takes_a_quantize_option(tmp_path, tiled):
    from texprep.context import RunContext

    asset = registry.run([registry.make("export.glb", name="s.glb", quantize=True)], tiled,
                         RunContext(out_dir=tmp_path))
    assert asset.outputs.quantization["texcoord"] == "unsigned short"
    assert glb_json(tmp_path / "s.glb")["extensionsRequired"][0] == "KHR_mesh_quantization"
    with pytest.raises(InputError, match="quantize"):
        registry.make("export.glb", quantize="yes")



@pytest.mark.parametrize("ext", [{"offset": [1.0]}, {"scale": "ab"}, {"rotation": None}, {"offset": [1e400, 0.0]}])
def test_a_malformed_texture_transform_is_an_input_error(ext):
    doc = {"materials": [{"normalTexture": {"index": 0, "extensions": {"KHR_texture_transform": ext}}}]}
    with pytest.raises(InputError, match="malformed KHR_texture_transform"):
        texture_transform(doc, 0, None)
