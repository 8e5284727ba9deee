"""export.web / texprep optimize: validator-clean with each option alone and all together, read back."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from gltf_validator import problems, validate_many
from python_deps import require_package
from web_assets import write_plain, write_web

from texprep.geometry.io import load_mesh
from texprep.gltf.read import read_glb, read_primitives
from texprep.web.options import WebOptions

require_package("meshoptimizer")

OPTIONS = {
    "plain": {"meshopt": False, "quantize": False, "reorder": False, "textures": "keep"},
    "meshopt": {"quantize": False, "textures": "keep"},
    "fallback": {"fallback": True, "quantize": False, "textures": "keep"},
    "quantize": {"meshopt": False, "textures": "keep"},
    "reorder": {"meshopt": False, "quantize": False, "textures": "keep"},
    "webp": {"meshopt": False, "quantize": False},
    "avif": {"meshopt": False, "quantize": False, "textures": "avif"},
    "png": {"meshopt": False, "quantize": False, "textures": "png", "max_texture": 64},
    "max_texture": {"meshopt": False, "quantize": False, "max_texture": 64},
    "lod": {"meshopt": False, "quantize": False, "textures": "keep", "lod": (0.5, 0.25)},
    "all": {"fallback": False, "textures": "webp", "max_texture": 64, "lod": (0.5, 0.25)},
    "all_avif_fallback": {"fallback": True, "textures": "avif", "max_texture": 64, "lod": (0.5,)},
}


def doc_of(path):
    raw = path.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    return json.loads(raw[20:20 + n])


def avif_only(report, doc):
    """The validator (2.0.0-dev.3.10) predates EXT_texture_avif: for an AVIF image it warns of an
    unknown mimeType and an unrecognised format. Those two, at an image whose mimeType is
    image/avif, are the only warnings we accept."""
    avif = {f"/images/{i}" for i, im in enumerate(doc.get("images", [])) if im.get("mimeType") == "image/avif"}

    def known(m):
        where = m["pointer"].removesuffix("/mimeType")
        return where in avif and m["code"] in ("VALUE_NOT_IN_LIST", "IMAGE_UNRECOGNIZED_FORMAT")

    return [m for m in problems(report) if not known(m)]


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("web")
    files = {key: write_web(tmp, f"{key}.glb", **opts) for key, opts in OPTIONS.items()}
    return tmp, files


@pytest.mark.slow
def test_every_option_is_validator_clean(outputs):
    _, files = outputs
    paths = [p for p, _ in files.values()]
    for key, report in zip(files, validate_many(paths), strict=True):
        assert report["issues"]["numErrors"] == 0, (key, report["issues"]["messages"][:5])
        assert avif_only(report, doc_of(files[key][0])) == [], (key, report["issues"]["messages"][:5])


@pytest.mark.slow
def test_extensions_match_the_options(outputs):
    _, files = outputs
    used = {k: set(doc_of(p).get("extensionsUsed", [])) for k, (p, _) in files.items()}
    required = {k: set(doc_of(p).get("extensionsRequired", [])) for k, (p, _) in files.items()}
    assert used["plain"] == set()
    assert "EXT_meshopt_compression" in required["meshopt"]
    assert "EXT_meshopt_compression" in used["fallback"] and "EXT_meshopt_compression" not in required["fallback"]
    assert "KHR_mesh_quantization" in required["quantize"]
    assert required["webp"] == {"EXT_texture_webp"} and required["avif"] == {"EXT_texture_avif"}
    assert used["lod"] == {"MSFT_lod"} and "MSFT_lod" not in required["lod"]
    assert {"EXT_meshopt_compression", "KHR_mesh_quantization", "EXT_texture_webp", "MSFT_lod"} <= used["all"]


@pytest.mark.slow
def test_texprep_reads_its_own_output_back(outputs, tmp_path):
    tmp, files = outputs
    ref = read_glb(write_plain(tmp_path))
    for key, (path, stats) in files.items():
        prims = read_primitives(path)
        assert len(prims) == 1, key  # LOD nodes are outside the scene: only level 0 is drawn
        mesh = load_mesh(path)  # the scene's primitives, placed (read_glb reads one-mesh files only)
        assert mesh.n_faces == ref.n_faces, key
        # the same surface: every vertex is on the reference (reordered, quantized within its bound)
        extent = np.ptp(ref.positions, axis=0).max()
        a = np.unique(np.round(ref.positions / extent, 3), axis=0)
        b = np.unique(np.round(mesh.positions / extent, 3), axis=0)
        assert abs(len(a) - len(b)) <= 0.02 * len(a), key
        if stats["geometry"]["position_max"]:  # 14-bit grid: sqrt(3)/2 of a step of E / 16382
            assert 0 < stats["geometry"]["position_fraction"] <= np.sqrt(3) / (4 * 8191) * 1.01, key
        assert np.allclose(np.sort(mesh.uvs[:, 0]), np.sort(ref.uvs[:, 0]), atol=1e-3), key


@pytest.mark.slow
def test_fallback_form_keeps_plain_data_and_required_form_has_none(outputs):
    _, files = outputs
    fb, req = doc_of(files["fallback"][0]), doc_of(files["meshopt"][0])
    assert len(fb["buffers"]) == 1
    assert req["buffers"][1]["extensions"]["EXT_meshopt_compression"] == {"fallback": True}
    assert "uri" not in req["buffers"][1]
    compressed = [v for v in req["bufferViews"] if "EXT_meshopt_compression" in v.get("extensions", {})]
    assert compressed and all(v["buffer"] == 1 for v in compressed)
    assert files["meshopt"][0].stat().st_size < files["plain"][0].stat().st_size


@pytest.mark.slow
def test_textures_keep_colour_space_and_size_limit(outputs):
    _, files = outputs
    tex = files["max_texture"][1]["textures"]
    assert tex and all(max(t["after"]) <= 64 for t in tex)
    roles = {t["role"] for t in tex}
    assert {"srgb", "normal", "linear"} <= roles
    assert all(t["mime"] == "image/webp" for t in files["webp"][1]["textures"])


@pytest.mark.slow
def test_measured_position_error_bounds_what_reads_back(outputs, tmp_path):
    """The error export.web reports (re-gridding texprep's 16-bit positions to 14 bits) plus the
    16-bit grid's own bound covers every vertex read back, and is not a loose guess."""
    from scipy.spatial import cKDTree

    ref = read_glb(write_plain(tmp_path))
    path, stats = outputs[1]["quantize"]
    mesh = load_mesh(path)
    extent = np.ptp(ref.positions, axis=0).max()
    d, _ = cKDTree(ref.positions).query(mesh.positions)
    reported = stats["geometry"]["position_max"]
    assert d.max() <= reported + 1.32e-5 * extent
    assert d.max() >= 0.25 * reported


@pytest.mark.slow
@pytest.mark.parametrize("name", ["CesiumMilkTruck.glb", "BoxTextured.glb", "DamagedHelmet.glb"])
def test_reference_files_optimize_clean_and_in_place(data_dir, tmp_path, name):
    """Node hierarchies, animation and several materials (CesiumMilkTruck): each mesh's
    dequantization goes to a child node, so the scene reads back where it was."""
    from scipy.spatial import cKDTree

    from texprep.web.run import optimize_file

    src = data_dir / "gltf-reference" / name
    out = tmp_path / "web.glb"
    summary = optimize_file(src, out, WebOptions(lod=(0.5,), simplify_error=None))  # every triangle kept
    report = validate_many([out])[0]
    # third-party inputs: DamagedHelmet has a normal map and no tangents (kept as it is)
    allowed = ("IMAGE_FEATURES_UNSUPPORTED", "MESH_PRIMITIVE_GENERATED_TANGENT_SPACE")
    assert report["issues"]["numErrors"] == 0 and problems(report, allowed) == []
    assert summary["bytes_out"] < summary["bytes_in"]
    a, b = load_mesh(src), load_mesh(out)
    extent = np.ptp(a.positions, axis=0).max()
    d, _ = cKDTree(a.positions).query(b.positions)
    assert d.max() < 2e-4 * extent  # every vertex where the source had one (14-bit grid)
    assert b.n_faces == a.n_faces
    # UVs: on [0, 1] as they are, else (DamagedHelmet) over their box with KHR_texture_transform
    assert (a.uvs is None) == (b.uvs is None)  # load_mesh drops a set some primitives lack (the truck)
    if a.uvs is not None:
        span = np.ptp(a.uvs, axis=0).max()
        d, _ = cKDTree(a.uvs).query(b.uvs)
        assert d.max() < 1e-4 * span
