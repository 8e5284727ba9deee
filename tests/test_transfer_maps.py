"""Texture transfer on small procedural glTFs: every baked texel checked against the source
texture read at the old UV by hand (wraps, KHR_texture_transform, a mirrored chart's normal
map re-expressed in the new frame, gutters down the mip chain, material merge)."""

from __future__ import annotations

import numpy as np
import pytest
from transfer_scenes import Scene, baked_image, cube, grid, interpolate, samples_at

from texprep.errors import InputError
from texprep.gltf.read import UvTransform, read_document, read_glb
from texprep.transfer import TransferOptions
from texprep.transfer.gutter import mip
from texprep.transfer.job import transfer_file

FAST = TransferOptions(size=256, padding=4, measure=False)
REPEAT, MIRROR = 10497, 33648


def sine_texture(n: int = 64) -> np.ndarray:
    """Periodic in u and v (continuous across a REPEAT wrap), sRGB 8-bit."""
    t = (np.arange(n) + 0.5) / n
    px = np.zeros((n, n, 4), np.uint8)
    px[..., 0] = (128 + 100 * np.sin(2 * np.pi * t))[None, :]
    px[..., 1] = (128 + 100 * np.cos(2 * np.pi * t))[:, None]
    px[..., 2], px[..., 3] = 90, 255
    return px


def read_sine(uv: np.ndarray) -> np.ndarray:
    """What sine_texture holds at glTF uv (REPEAT)."""
    return np.column_stack([128 + 100 * np.sin(2 * np.pi * uv[:, 0]), 128 + 100 * np.cos(2 * np.pi * uv[:, 1])])


def centroids(faces_pos: np.ndarray, keep) -> np.ndarray:
    c = faces_pos.mean(axis=1)
    return c[keep(c)]


def plane_scene(tmp_path, uv_of, material_extra=None, px=None, wrap=(REPEAT, REPEAT)):
    pos, faces = grid(8)
    s = Scene()
    tex = s.texture(sine_texture() if px is None else px, wrap)
    info = {"index": tex, **(material_extra or {})}
    m = s.material({"pbrMetallicRoughness": {"baseColorTexture": info, "metallicFactor": 0.0}})
    s.primitive(pos, faces, uv_of(pos), m)
    return s.write(tmp_path / "in.glb"), pos, faces


def test_tiling_uvs_outside_unit_square_repeat(tmp_path):
    src, pos, faces = plane_scene(tmp_path, lambda p: np.column_stack([3 * p[:, 0] - 1, 2.5 * p[:, 1] - 0.7]))
    out = tmp_path / "out.glb"
    transfer_file(src, out, FAST)
    pts = centroids(pos[faces], lambda c: np.ones(len(c), bool))
    got = samples_at(out, "baseColorTexture", pts)[:, :2].astype(float)
    want = read_sine(np.column_stack([3 * pts[:, 0] - 1, 2.5 * pts[:, 1] - 0.7]))
    err = np.abs(got - want)
    assert err.mean() < 4 and err.max() < 16, (err.mean(), err.max())


def test_mirrored_repeat_is_a_triangle_wave(tmp_path):
    n = 64
    ramp = np.zeros((n, n, 4), np.uint8)
    ramp[..., 0] = np.round((np.arange(n) + 0.5) / n * 255)[None, :]
    ramp[..., 1], ramp[..., 3] = 128, 255
    src, pos, faces = plane_scene(tmp_path, lambda p: np.column_stack([3 * p[:, 0] - 1, p[:, 1]]), px=ramp,
                                  wrap=(MIRROR, REPEAT))
    out = tmp_path / "out.glb"
    transfer_file(src, out, FAST)
    u = lambda c: 3 * c[:, 0] - 1  # noqa: E731
    pts = centroids(pos[faces], lambda c: np.abs(u(c) - np.round(u(c))) > 0.08)  # off the folds
    m = np.mod(u(pts), 2.0)
    want = np.where(m > 1, 2 - m, m) * 255
    got = samples_at(out, "baseColorTexture", pts)[:, 0].astype(float)
    err = np.abs(got - want)
    assert err.mean() < 5 and err.max() < 16, (err.mean(), err.max())
    repeat = np.mod(u(pts), 1.0) * 255  # what a plain REPEAT would give: far off in the odd tiles
    assert np.abs(got - repeat).max() > 100


def test_khr_texture_transform(tmp_path):
    t = UvTransform((0.1, 0.2), 0.3, (2.0, 1.5))
    ext = {"extensions": {"KHR_texture_transform": {"offset": list(t.offset), "rotation": t.rotation,
                                                     "scale": list(t.scale)}}}
    raw = lambda p: np.column_stack([p[:, 0], 1 - p[:, 1]])  # noqa: E731
    src, pos, faces = plane_scene(tmp_path, raw, ext)
    out = tmp_path / "out.glb"
    transfer_file(src, out, FAST)
    pts = centroids(pos[faces], lambda c: np.ones(len(c), bool))
    got = samples_at(out, "baseColorTexture", pts)[:, :2].astype(float)
    err = np.abs(got - read_sine(t.apply(raw(pts))))
    assert err.mean() < 4 and err.max() < 16, (err.mean(), err.max())
    plain = np.abs(got - read_sine(raw(pts)))  # the transform was applied: without it, far off
    assert plain.mean() > 20


def test_mirrored_chart_normal_map_is_re_expressed(tmp_path):
    """Half the plane's old chart is mirrored (u = 1 - x): the same tangent-space tilt means +x
    on one half and -x on the other. Decoded with the output's own tangents it must still."""
    pos, faces = grid(8)
    uv = np.column_stack([np.where(pos[:, 0] <= 0.5, pos[:, 0], 1 - pos[:, 0]), 1 - pos[:, 1]])
    tilt = np.array([0.3, 0.0, np.sqrt(1 - 0.09)])
    px = np.zeros((16, 16, 4), np.uint8)
    px[...] = np.r_[np.round((tilt * 0.5 + 0.5) * 255), 255]
    s = Scene()
    m = s.material({"normalTexture": {"index": s.texture(px)}, "pbrMetallicRoughness": {"metallicFactor": 0.0}})
    s.primitive(pos, faces, uv, m)
    src = s.write(tmp_path / "in.glb")
    out = tmp_path / "out.glb"
    transfer_file(src, out, FAST)
    mesh = read_glb(out)
    pts = centroids(pos[faces], lambda c: np.abs(c[:, 0] - 0.5) > 0.13)
    texel = samples_at(out, "normalTexture", pts)[:, :3] / 255.0 * 2 - 1
    t4 = interpolate(mesh, pts, mesh.tangents)
    n = np.array([0.0, 0.0, 1.0])
    t = t4[:, :3] - n * (t4[:, :3] @ n)[:, None]
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t) * np.sign(t4[:, 3:4])
    world = t * texel[:, :1] + b * texel[:, 1:2] + n * texel[:, 2:3]
    world /= np.linalg.norm(world, axis=1, keepdims=True)
    want = np.where((pts[:, 0] < 0.5)[:, None], tilt, tilt * [-1, 1, 1])
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", world, want), -1, 1)))
    assert angle.max() < 3.0, angle.max()


def test_gutters_keep_mip_level_3_free_of_black(tmp_path):
    pos, faces, normals, uv = cube(4)
    grey = np.full((8, 8, 4), 160, np.uint8)
    grey[..., 3] = 255
    s = Scene()
    m = s.material({"pbrMetallicRoughness": {"baseColorTexture": {"index": s.texture(grey)}}})
    s.primitive(pos, faces, uv, m, normals)
    src = s.write(tmp_path / "in.glb")
    out = tmp_path / "out.glb"
    summary = transfer_file(src, out, FAST)
    assert 0.2 < summary["coverage"] < 0.95  # several charts with gutters between them
    level3 = mip(baked_image(out, "baseColorTexture")[..., :3].astype(float), 3)
    assert level3.shape[:2] == (32, 32)
    assert np.abs(level3 - 160).max() < 3  # no texel of level 3 darkened by an unfilled gutter


def test_materials_merge_into_one_and_factors_are_baked(tmp_path):
    s = Scene()
    pos, faces = grid(4)
    textured = s.material({"pbrMetallicRoughness": {"baseColorTexture": {"index": s.texture(sine_texture())},
                                                    "metallicFactor": 1.0}})
    blue = s.material({"pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.6, 0.9, 1.0], "metallicFactor": 0.0,
                                                "roughnessFactor": 0.5}})
    s.primitive(pos, faces, np.column_stack([pos[:, 0], 1 - pos[:, 1]]), textured)
    s.primitive(pos + [2, 0, 0], faces, None, blue)
    src = s.write(tmp_path / "in.glb")
    out = tmp_path / "out.glb"
    summary = transfer_file(src, out, FAST)
    doc, _ = read_document(out)
    assert summary["draw_calls"] == {"before": 2, "after": 1}
    assert len(doc["materials"]) == 1 and len(doc["meshes"][0]["primitives"]) == 1
    pbr = doc["materials"][0]["pbrMetallicRoughness"]
    assert pbr["baseColorFactor"] == [1.0, 1.0, 1.0, 1.0] and pbr["metallicFactor"] == 1.0
    at_blue = np.array([[2.37, 0.41, 0.0], [2.63, 0.71, 0.0]])
    colour = samples_at(out, "baseColorTexture", at_blue)[:, :3].astype(float)
    assert np.abs(colour - [124, 203, 243]).max() < 3  # sRGB of (0.2, 0.6, 0.9)
    orm = samples_at(out, "metallicRoughnessTexture", np.vstack([at_blue, [[0.37, 0.41, 0.0]]]))
    assert np.abs(orm[:2, 1:3].astype(float) - [128, 0]).max() < 2  # roughness 0.5, metal 0 baked in
    assert orm[2, 2] == 255  # the textured material's metallicFactor 1


def test_incompatible_materials_stay_apart_on_one_atlas(tmp_path):
    s = Scene()
    pos, faces = grid(4)
    a = s.material({"pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]}})
    b = s.material({"name": "glass", "alphaMode": "BLEND", "doubleSided": True,
                    "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 1, 0.4]}})
    s.primitive(pos, faces, None, a)
    s.primitive(pos + [2, 0, 0], faces, None, b)
    out = tmp_path / "out.glb"
    summary = transfer_file(s.write(tmp_path / "in.glb"), out, FAST)
    doc, _ = read_document(out)
    assert len(doc["materials"]) == 2 and len(doc["meshes"][0]["primitives"]) == 2
    assert {m["alphaMode"] for m in doc["materials"]} == {"OPAQUE", "BLEND"}
    assert len(doc["images"]) == len({t["source"] for t in doc["textures"]})  # one atlas, images shared
    assert any("glass (BLEND, double-sided)" in w for w in summary["warnings"])
    alpha = samples_at(out, "baseColorTexture", np.array([[2.4, 0.4, 0.0]]))
    assert alpha.shape[1] == 4 and abs(int(alpha[0, 3]) - 102) <= 1  # 0.4 kept in the alpha channel


def test_never_writes_over_its_input_or_a_users_file(tmp_path):
    src, _, _ = plane_scene(tmp_path, lambda p: p[:, :2])
    before = src.read_bytes()
    with pytest.raises(InputError, match="over an input"):
        transfer_file(src, src, FAST, overwrite=True)
    user = tmp_path / "user.glb"
    user.write_bytes(b"mine")
    with pytest.raises(InputError, match="texprep did not write it"):
        transfer_file(src, user, FAST)
    assert src.read_bytes() == before and user.read_bytes() == b"mine"
    out = tmp_path / "out.glb"
    transfer_file(src, out, FAST)
    transfer_file(src, out, FAST)  # its own earlier output: replaced


@pytest.mark.slow  # the whole command in process: typer, the load stage, a GL bake
def test_command_and_stage(tmp_path):
    """`texprep transfer` runs load -> bake.transfer; --json prints the summary; bad options are
    refused before any work, naming the flag."""
    import json

    from typer.testing import CliRunner

    from texprep import registry
    from texprep.cli.app import app

    src, _, _ = plane_scene(tmp_path, lambda p: p[:, :2])
    out = tmp_path / "cli.glb"
    res = CliRunner().invoke(app, ["transfer", str(src), "-o", str(out), "--size", "128", "--no-measure", "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output)
    assert summary["size"] == 128 and summary["output"] == str(out) and out.is_file()
    res = CliRunner().invoke(app, ["transfer", str(src), "-o", str(tmp_path / "x.glb"), "--size", "100"])
    assert res.exit_code == 2 and "--size must be a power of two" in res.output
    assert not (tmp_path / "x.glb").exists()
    with pytest.raises(InputError, match="unknown option 'sise'"):
        registry.make("bake.transfer", sise=128)
    assert "bake.transfer" in registry.names()


def test_bad_inputs_are_one_line_errors(tmp_path):
    obj = tmp_path / "cube.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError, match="reads a glTF"):
        transfer_file(obj, tmp_path / "o.glb", FAST)
    with pytest.raises(InputError, match="power of two"):
        TransferOptions(size=8192 * 2)
    with pytest.raises(InputError, match="size or texel_density"):
        TransferOptions(size=256, texel_density=100.0)
    src, _, _ = plane_scene(tmp_path, lambda p: p[:, :2])
    with pytest.raises(InputError, match="must be a .glb"):
        transfer_file(src, tmp_path / "o.gltf", FAST)
    assert not list(tmp_path.glob("o.*"))


@pytest.mark.slow  # the Khronos validator runs in node
def test_groups_emission_and_ao_are_validator_clean(tmp_path):
    from gltf_validator import problems, validate

    s = Scene()
    pos, faces = grid(4)
    a = s.material({"pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]}, "emissiveFactor": [0.2, 0.1, 0]})
    b = s.material({"name": "leaves", "alphaMode": "MASK", "alphaCutoff": 0.3,
                    "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 1, 0.4]}})
    s.primitive(pos, faces, None, a)
    s.primitive(pos + [2, 0, 0], faces, None, b)
    out = tmp_path / "groups.glb"
    transfer_file(s.write(tmp_path / "in.glb"), out, TransferOptions(size=128, measure=False, bake_ao=True, ao_rays=8))
    doc, _ = read_document(out)
    assert {m.get("alphaCutoff") for m in doc["materials"]} == {None, 0.3}
    assert all("occlusionTexture" in m and "emissiveTexture" in m for m in doc["materials"])
    assert not problems(validate(out))
