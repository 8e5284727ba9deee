"""glTF output: gather/encode, GLB layout, Khronos validator, round trip, determinism."""

from __future__ import annotations

import io
import json
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh
from gltf_validator import THIRD_PARTY_WARNINGS, assert_valid, problems, validate, validate_many
from PIL import Image

from texprep import __version__
from texprep.errors import InputError
from texprep.gltf import encode_glb, gather, read_glb, stamped_pieces, write_glb
from texprep.gltf.model import GltfModel
from texprep.types import Asset, MaterialPack, Mesh, TextureMap

F32 = 1e-6  # float32 round-trip tolerance for unit-scale values
NO_TANGENTS = "MESH_PRIMITIVE_GENERATED_TANGENT_SPACE"  # normal map, no TANGENT: allowed


def sphere_mesh(subdivisions: int = 3, name: str = "ball") -> Mesh:
    """Icosphere with spherical UVs in tiles (outside [0, 1]) and simple unit tangents."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    n = np.asarray(s.vertex_normals)
    uv = np.column_stack(
        [
            np.arctan2(n[:, 1], n[:, 0]) / np.pi * 2.0,
            np.arccos(np.clip(n[:, 2], -1, 1)) / np.pi * 3.0,
        ]
    )
    t = np.cross([0.0, 0.0, 1.0], n)
    t[np.linalg.norm(t, axis=1) < 1e-9] = [1.0, 0.0, 0.0]  # the poles
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    w = np.where(n[:, 0] > 0, 1.0, -1.0)  # both handedness values appear
    return Mesh(s.vertices * 2.5, s.faces, n, uv, np.column_stack([t, w]), name=name)


def grid_mesh(side: int) -> Mesh:
    """A flat side x side vertex grid (normal +z, tangent +x)."""
    ii, jj = np.meshgrid(np.arange(side), np.arange(side), indexing="ij")
    pos = np.column_stack([ii.ravel(), jj.ravel(), np.zeros(side * side)]) / side
    q = (ii[:-1, :-1] * side + jj[:-1, :-1]).ravel()
    faces = np.concatenate(
        [np.column_stack([q, q + side, q + 1]), np.column_stack([q + 1, q + side, q + side + 1])]
    )
    n = np.tile([0.0, 0.0, 1.0], (side * side, 1))
    t = np.tile([1.0, 0.0, 0.0, 1.0], (side * side, 1))
    return Mesh(pos, faces, n, pos[:, :2] * 4.0, t, name="grid")


def texmap(role: str, path: Path, colorspace: str = "linear") -> TextureMap:
    with Image.open(path) as img:
        w, h, c = img.width, img.height, len(img.getbands())
    return TextureMap(
        role, path, w, h, c, 8, colorspace, normal_convention="gl" if role == "normal" else None
    )


@pytest.fixture
def pack(tmp_path: Path) -> MaterialPack:
    """albedo PNG (sRGB), normal PNG, ARM JPEG: small, distinct, written with Pillow."""
    rng = np.random.default_rng(7)
    Image.fromarray(rng.integers(0, 255, (32, 64, 3), dtype=np.uint8)).save(tmp_path / "albedo.png")
    normal = np.zeros((16, 16, 3), np.uint8) + np.array([128, 128, 255], np.uint8)
    Image.fromarray(normal).save(tmp_path / "normal.png")
    Image.fromarray(rng.integers(0, 255, (16, 16, 3), dtype=np.uint8)).save(
        tmp_path / "arm.jpg", quality=90
    )
    maps = {
        "albedo": texmap("albedo", tmp_path / "albedo.png", "srgb"),
        "normal": texmap("normal", tmp_path / "normal.png"),
        "arm": texmap("arm", tmp_path / "arm.jpg"),
    }
    return MaterialPack("test_material", maps, (64, 32))


def glb_json(path: Path) -> dict:
    data = path.read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    return json.loads(data[20 : 20 + length])


def embedded_image(path: Path, doc: dict, image_index: int) -> bytes:
    data = path.read_bytes()
    (json_len,) = struct.unpack_from("<I", data, 12)
    bin_start = 20 + json_len + 8
    view = doc["bufferViews"][doc["images"][image_index]["bufferView"]]
    return data[
        bin_start + view["byteOffset"] : bin_start + view["byteOffset"] + view["byteLength"]
    ]


def test_textured_glb_passes_validator_with_no_warnings(tmp_path, pack):
    mesh = sphere_mesh()
    out = write_glb(Asset(mesh, pack), tmp_path / "ball.glb")
    report = assert_valid(out)
    assert report["issues"]["numWarnings"] == 0
    info = report["info"]
    assert info["totalTriangleCount"] == mesh.n_faces
    assert info["totalVertexCount"] == mesh.n_vertices
    assert info["hasTextures"] and info["materialCount"] == 1
    assert [r["mimeType"] for r in info["resources"][1:]] == [
        "image/png",
        "image/jpeg",
        "image/png",
    ]


def test_layout_alignment_and_chunks(tmp_path, pack):
    out = write_glb(Asset(sphere_mesh(2), pack), tmp_path / "a.glb")
    data = out.read_bytes()
    magic, version, total = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, total) == (b"glTF", 2, len(data))
    json_len, json_kind = struct.unpack_from("<II", data, 12)
    bin_len, bin_kind = struct.unpack_from("<II", data, 20 + json_len)
    assert (json_kind, bin_kind) == (0x4E4F534A, 0x004E4942)
    assert json_len % 4 == 0 and bin_len % 4 == 0 and 28 + json_len + bin_len == len(data)
    doc = glb_json(out)
    assert doc["buffers"] == [{"byteLength": bin_len}]
    assert all(v["byteOffset"] % 4 == 0 for v in doc["bufferViews"])
    image_views = {img["bufferView"] for img in doc["images"]}
    for i, view in enumerate(doc["bufferViews"]):
        assert ("target" in view) == (i not in image_views)  # images have no GPU target
    record = doc["asset"].pop("extras")["texprep"]  # ownership stamp (docs/safety.md)
    assert record["command"] == "write_glb" and record["version"] == __version__ and len(record["sha256"]) == 64
    assert doc["asset"] == {"generator": f"texprep {__version__}", "version": "2.0"}


def test_round_trip_equals_written_within_float32(tmp_path):
    mesh = sphere_mesh()
    back = read_glb(write_glb(Asset(mesh), tmp_path / "rt.glb"))
    assert back.name == "ball"
    np.testing.assert_array_equal(back.indices, mesh.indices)
    np.testing.assert_allclose(back.positions, mesh.positions, atol=2.5 * F32)
    np.testing.assert_allclose(back.normals, mesh.normals, atol=F32)
    np.testing.assert_allclose(back.tangents, mesh.tangents, atol=F32)
    np.testing.assert_allclose(back.uvs, mesh.uvs, atol=4 * F32)  # v flipped back on read
    assert set(np.unique(back.tangents[:, 3])) == {-1.0, 1.0}


def test_written_v_is_flipped_to_top_left(tmp_path):
    mesh = Mesh(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], uvs=[[0.25, 0.0], [1.0, 0.25], [-1.5, 2.0]]
    )
    out = write_glb(Asset(mesh), tmp_path / "tri.glb")
    doc = glb_json(out)
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]]
    data = out.read_bytes()
    start = (
        28
        + struct.unpack_from("<I", data, 12)[0]
        + doc["bufferViews"][acc["bufferView"]]["byteOffset"]
    )
    raw = np.frombuffer(data, "<f4", 6, start).reshape(3, 2)
    np.testing.assert_array_equal(raw, [[0.25, 1.0], [1.0, 0.75], [-1.5, -1.0]])
    assert_valid(out)


def test_same_input_same_bytes(tmp_path, pack):
    asset = Asset(sphere_mesh(), pack)
    a = write_glb(asset, tmp_path / "a.glb").read_bytes()
    b = write_glb(asset, tmp_path / "b.glb").read_bytes()
    assert a == b
    assert b"".join(stamped_pieces(gather(asset))) == a  # the streamed write equals the in-memory encode
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write left no temp file behind


@pytest.mark.parametrize(("n_vertices", "expect"), [(65535, 5123), (65536, 5125)])
def test_index_type_boundary(n_vertices, expect):
    # max index 65534 fits uint16; 65535 is uint16's primitive-restart value, so uint32
    pos = np.zeros((n_vertices, 3))
    pos[:, 0] = np.arange(n_vertices)
    pos[:, 1] = np.arange(n_vertices) % 2
    faces = [[0, 1, n_vertices - 1]]
    model = gather(Asset(Mesh(pos, faces)))
    prim = model.doc["meshes"][0]["primitives"][0]
    assert model.doc["accessors"][prim["indices"]]["componentType"] == expect


def test_uint16_and_uint32_meshes_validate(tmp_path):
    small = write_glb(Asset(sphere_mesh(2)), tmp_path / "small.glb")
    big_mesh = grid_mesh(260)  # 67,600 vertices
    big = write_glb(Asset(big_mesh), tmp_path / "big.glb")
    types = []
    for path, report in zip((small, big), validate_many([small, big]), strict=True):
        assert not problems(report), report["issues"]["messages"][:5]
        doc = glb_json(path)
        types.append(
            doc["accessors"][doc["meshes"][0]["primitives"][0]["indices"]]["componentType"]
        )
    assert types == [5123, 5125]
    np.testing.assert_array_equal(read_glb(big).indices, big_mesh.indices)


def test_arm_is_one_texture_referenced_twice(tmp_path, pack):
    out = write_glb(Asset(sphere_mesh(1), pack), tmp_path / "m.glb")
    doc = glb_json(out)
    assert len(doc["images"]) == len(doc["textures"]) == 3
    mat = doc["materials"][0]
    pbr = mat["pbrMetallicRoughness"]
    assert mat["name"] == "test_material"
    assert pbr["metallicRoughnessTexture"]["index"] == mat["occlusionTexture"]["index"]
    tex = {
        "albedo": pbr["baseColorTexture"]["index"],
        "arm": mat["occlusionTexture"]["index"],
        "normal": mat["normalTexture"]["index"],
    }
    assert len(set(tex.values())) == 3
    assert doc["samplers"] == [
        {"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}
    ]
    for role, t in tex.items():
        image = doc["textures"][t]["source"]
        blob = embedded_image(out, doc, image)
        source = pack.get(role).path
        assert blob == source.read_bytes()  # embedded unchanged: Pillow wrote no colour chunks
        with Image.open(io.BytesIO(blob)) as img, Image.open(source) as ref:
            assert img.size == ref.size
            np.testing.assert_array_equal(np.asarray(img), np.asarray(ref))
        assert doc["images"][image]["mimeType"] == ("image/jpeg" if role == "arm" else "image/png")


def test_same_file_for_two_roles_is_embedded_once(tmp_path, pack):
    maps = dict(pack.maps)
    maps["normal"] = maps["albedo"]  # nonsense, but must not duplicate the bytes
    doc = gather(Asset(sphere_mesh(1), MaterialPack("dup", maps, (1, 1)))).doc
    assert len(doc["images"]) == len(doc["textures"]) == 2
    mat = doc["materials"][0]
    assert mat["normalTexture"]["index"] == mat["pbrMetallicRoughness"]["baseColorTexture"]["index"]


def test_optional_parts_absent(tmp_path, pack):
    full = sphere_mesh(1)
    cases = {
        "no_material": (Asset(full), {"POSITION", "NORMAL", "TANGENT", "TEXCOORD_0"}),
        "no_tangents": (
            Asset(full.replace(tangents=None), pack),
            {"POSITION", "NORMAL", "TEXCOORD_0"},
        ),
        "no_uvs": (Asset(full.replace(uvs=None, tangents=None), pack), {"POSITION", "NORMAL"}),
        "positions_only": (
            Asset(full.replace(uvs=None, tangents=None, normals=None)),
            {"POSITION"},
        ),
    }
    paths = {k: write_glb(a, tmp_path / f"{k}.glb") for k, (a, _) in cases.items()}
    for (key, (_, attrs)), report in zip(cases.items(), validate_many(paths.values()), strict=True):
        allowed = [NO_TANGENTS] if key == "no_tangents" else []
        assert not problems(report, allowed), (key, report["issues"]["messages"])
        doc = glb_json(paths[key])
        prim = doc["meshes"][0]["primitives"][0]
        assert set(prim["attributes"]) == attrs, key
    assert "materials" not in glb_json(paths["no_material"])
    no_uv = glb_json(paths["no_uvs"])
    assert "images" not in no_uv and "textures" not in no_uv
    assert "baseColorTexture" not in no_uv["materials"][0]["pbrMetallicRoughness"]


def test_normals_and_tangents_are_made_unit_and_signs_exact(tmp_path):
    mesh = sphere_mesh(2)
    normals = mesh.normals * np.linspace(0.1, 7.0, mesh.n_vertices)[:, None]
    normals[5] = 0.0  # a degenerate normal must not reach the file
    tangents = mesh.tangents.copy()
    tangents[:, :3] *= 3.0
    tangents[:, 3] *= 0.37  # handedness sign kept, magnitude forced to 1
    tangents[9, :3] = np.nan
    out = write_glb(Asset(mesh.replace(normals=normals, tangents=tangents)), tmp_path / "n.glb")
    assert_valid(out)
    back = read_glb(out)
    n32 = back.normals.astype(np.float32)
    assert np.abs(np.linalg.norm(n32, axis=1) - 1).max() < 1e-6
    np.testing.assert_allclose(back.normals[6:], mesh.normals[6:], atol=F32)
    np.testing.assert_array_equal(back.tangents[:, 3], np.sign(mesh.tangents[:, 3]))
    assert np.abs(np.linalg.norm(back.tangents[:, :3], axis=1) - 1).max() < 1e-6


def test_position_min_max_are_the_float32_values_written(tmp_path):
    mesh = sphere_mesh(1)
    mesh = mesh.replace(positions=mesh.positions * np.pi + 0.1)  # not float32-exact
    out = write_glb(Asset(mesh), tmp_path / "mm.glb")
    doc = glb_json(out)
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    p32 = mesh.positions.astype(np.float32)
    assert acc["min"] == p32.min(axis=0).tolist() and acc["max"] == p32.max(axis=0).tolist()
    assert acc["min"] != mesh.positions.min(axis=0).tolist()  # the float64 values would be wrong
    assert_valid(out)


def test_validator_harness_catches_a_broken_file(tmp_path):
    model = gather(Asset(sphere_mesh(1)))
    acc = model.doc["accessors"][0]
    acc["min"] = [v - 1.0 for v in acc["min"]]  # a lie the validator must spot
    bad = tmp_path / "bad.glb"
    bad.write_bytes(encode_glb(model))
    report = validate(bad)
    assert report["issues"]["numErrors"] >= 1
    assert "ACCESSOR_MIN_MISMATCH" in {m["code"] for m in report["issues"]["messages"]}
    with pytest.raises(AssertionError, match="ACCESSOR_MIN_MISMATCH"):
        assert_valid(bad)


def test_trimesh_loads_our_glb(tmp_path, pack):
    mesh = sphere_mesh(2)
    out = write_glb(Asset(mesh, pack), tmp_path / "tm.glb")
    loaded = trimesh.load(out, force="mesh", process=False)
    assert len(loaded.faces) == mesh.n_faces
    np.testing.assert_allclose(loaded.vertices, mesh.positions, atol=2.5 * F32)
    np.testing.assert_array_equal(loaded.faces, mesh.indices)
    np.testing.assert_allclose(loaded.visual.uv, mesh.uvs, atol=4 * F32)  # trimesh flips v back too
    assert np.asarray(loaded.visual.material.baseColorTexture).shape == (32, 64, 3)


def test_other_formats_are_converted_to_png(tmp_path):
    rgb = np.arange(8 * 8 * 3, dtype=np.uint8).reshape(8, 8, 3)
    Image.fromarray(rgb).save(tmp_path / "albedo.tif")
    maps = {"albedo": TextureMap("albedo", tmp_path / "albedo.tif", 8, 8, 3, 8, "srgb")}
    out = write_glb(Asset(sphere_mesh(1), MaterialPack("tif", maps, (8, 8))), tmp_path / "t.glb")
    assert_valid(out)
    doc = glb_json(out)
    assert doc["images"][0]["mimeType"] == "image/png"
    with Image.open(io.BytesIO(embedded_image(out, doc, 0))) as img:
        assert img.format == "PNG"
        np.testing.assert_array_equal(np.asarray(img), rgb)


def test_float_image_and_missing_file_are_clear_errors(tmp_path):
    Image.fromarray(np.ones((4, 4), np.float32)).save(tmp_path / "height.tif")
    float_map = TextureMap("albedo", tmp_path / "height.tif", 4, 4, 1, 32, "linear")
    with pytest.raises(InputError, match="float or 32-bit"):
        gather(Asset(sphere_mesh(1), MaterialPack("f", {"albedo": float_map}, (4, 4))))
    gone = TextureMap("arm", tmp_path / "nope.png", 4, 4, 3, 8, "linear")
    with pytest.raises(InputError, match="nope.png"):
        gather(Asset(sphere_mesh(1), MaterialPack("g", {"arm": gone}, (4, 4))))


def test_colour_metadata_is_stripped_pixels_kept(tmp_path):
    # an ICC profile makes the validator warn (IMAGE_FEATURES_UNSUPPORTED); glTF ignores it
    from PIL import ImageCms

    icc = ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()
    rgb = np.random.default_rng(3).integers(0, 255, (16, 16, 3), dtype=np.uint8)
    Image.fromarray(rgb).save(tmp_path / "a.png", icc_profile=icc)
    Image.fromarray(rgb).save(tmp_path / "arm.jpg", icc_profile=icc, quality=95)
    maps = {
        "albedo": TextureMap("albedo", tmp_path / "a.png", 16, 16, 3, 8, "srgb"),
        "arm": TextureMap("arm", tmp_path / "arm.jpg", 16, 16, 3, 8, "linear"),
    }
    out = write_glb(
        Asset(sphere_mesh(1), MaterialPack("icc", maps, (16, 16))), tmp_path / "icc.glb"
    )
    report = assert_valid(out)
    assert report["issues"]["numWarnings"] == 0
    doc = glb_json(out)
    for i, src in enumerate((tmp_path / "a.png", tmp_path / "arm.jpg")):
        blob = embedded_image(out, doc, i)
        assert b"ICC_PROFILE" not in blob and b"iCCP" not in blob and len(blob) < src.stat().st_size
        with Image.open(io.BytesIO(blob)) as img, Image.open(src) as ref:
            np.testing.assert_array_equal(np.asarray(img), np.asarray(ref))


def test_unknown_warning_codes_cannot_be_allowed(tmp_path):
    out = write_glb(Asset(sphere_mesh(1)), tmp_path / "x.glb")
    with pytest.raises(ValueError, match="catalogue"):
        assert_valid(out, allowed_warnings=["ACCESSOR_NON_UNIT"])


def test_bad_inputs_raise_input_error(pack):
    empty = Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    with pytest.raises(InputError, match="empty"):
        gather(Asset(empty))
    huge = sphere_mesh(1)
    with pytest.raises(InputError, match="non-finite"):
        gather(Asset(huge.replace(positions=huge.positions * 1e300)))
    dx = dict(pack.maps)
    dx["normal"] = TextureMap(
        "normal", pack.get("normal").path, 16, 16, 3, 8, "linear", normal_convention="dx"
    )
    with pytest.raises(InputError, match="'dx'"):
        gather(Asset(sphere_mesh(1), MaterialPack("dx", dx, (1, 1))))


def test_gather_and_encode_are_separate_steps():
    model = gather(Asset(sphere_mesh(1)))
    assert isinstance(model, GltfModel)
    assert "bufferViews" not in model.doc and "buffers" not in model.doc  # layout is encode's job
    assert all("byteOffset" not in a for a in model.doc["accessors"])
    assert encode_glb(model)[:4] == b"glTF"


def test_real_models_read_and_rewrite(tmp_path, data_dir):
    ref = data_dir / "gltf-reference"
    sphere_gltf = ref / "blender_io_01_textured_sphere" / "01_textured_sphere.gltf"
    helmet = read_glb(ref / "DamagedHelmet.glb")
    sphere = read_glb(sphere_gltf)  # .gltf with an external .bin, written by Blender
    assert helmet.n_faces == 15452 and helmet.tangents is None and helmet.uvs is not None
    assert sphere.n_faces == 960 and sphere.tangents is not None
    assert set(np.unique(sphere.tangents[:, 3])) <= {-1.0, 1.0}
    crow = data_dir / "models" / "polyhaven" / "crowbar_01" / "textures"
    maps = {
        "albedo": texmap("albedo", crow / "crowbar_01_diff_1k.jpg", "srgb"),
        "arm": texmap("arm", crow / "crowbar_01_arm_1k.jpg"),
        "normal": texmap("normal", crow / "crowbar_01_nor_gl_1k.jpg"),
    }
    pack = MaterialPack("crowbar", maps, (1024, 1024))
    outs = [
        write_glb(Asset(helmet, pack), tmp_path / "helmet.glb"),
        write_glb(Asset(sphere, pack), tmp_path / "sphere.glb"),
    ]
    reports = validate_many([*outs, sphere_gltf])
    # the helmet has no TANGENT, so the normal map raises exactly the one allowed warning
    assert [m["code"] for m in reports[0]["issues"]["messages"] if m["severity"] == 1] == [
        NO_TANGENTS
    ]
    assert not problems(reports[0], [NO_TANGENTS])
    assert reports[1]["issues"]["numWarnings"] == 0 and not problems(reports[1])
    # the harness also validates third-party .gltf with external resources
    assert not problems(reports[2], THIRD_PARTY_WARNINGS)
    assert reports[2]["info"]["totalTriangleCount"] == 960
    back = read_glb(outs[1])
    np.testing.assert_allclose(back.uvs, sphere.uvs, atol=4 * F32)
    np.testing.assert_allclose(back.tangents, sphere.tangents, atol=F32)


def test_with_real_mikktspace_tangents(tmp_path, pack):
    from texprep.geometry.tangents import compute_tangents

    mesh = compute_tangents(sphere_mesh(2).replace(tangents=None))  # may split vertices
    assert mesh.tangents.shape == (mesh.n_vertices, 4) and set(np.unique(mesh.tangents[:, 3])) <= {-1.0, 1.0}
    out = write_glb(Asset(mesh, pack), tmp_path / "mikk.glb")
    report = assert_valid(out)
    assert report["issues"]["numWarnings"] == 0
    back = read_glb(out)
    np.testing.assert_allclose(back.tangents, mesh.tangents, atol=F32)
    np.testing.assert_allclose(back.uvs, mesh.uvs, atol=4 * F32)
