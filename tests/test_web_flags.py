"""The --web flags of `texprep unwrap`, `bake` and `transfer`: each writes a validator-clean web glb
that texprep reads back and renders, with each option alone and all together (docs/web.md)."""

from __future__ import annotations

import json
import struct
import subprocess
import sys

import numpy as np
import pytest
from gltf_validator import problems, validate_many
from python_deps import require_package
from web_assets import write_plain

from texprep import registry
from texprep.cli import flags
from texprep.errors import InputError
from texprep.geometry.io import load_mesh
from texprep.ownership import glb_record
from texprep.samples.packs import write_sample_pack
from texprep.unwrap_job import unwrap_stages
from texprep.uv_options import uv_options
from texprep.web.options import WebOptions

require_package("meshoptimizer")

# flags -> the extensions the web glb must require (and, where listed, must not use)
UNWRAP_CASES = {
    "web": (["--web"], {"EXT_meshopt_compression", "KHR_mesh_quantization", "EXT_texture_webp"}, set()),
    "no_meshopt": (["--no-meshopt"], {"KHR_mesh_quantization", "EXT_texture_webp"}, {"EXT_meshopt_compression"}),
    "no_quantize": (["--no-quantize"], {"EXT_meshopt_compression"}, {"KHR_mesh_quantization"}),
    "avif": (["--textures", "avif"], {"EXT_texture_avif"}, {"EXT_texture_webp"}),
    "png": (["--textures", "png"], set(), {"EXT_texture_webp", "EXT_texture_avif"}),
    "keep": (["--textures", "keep"], set(), {"EXT_texture_webp", "EXT_texture_avif"}),
    "max_texture": (["--max-texture", "32"], {"EXT_texture_webp"}, set()),
    "lod": (["--lod", "0.5"], {"EXT_meshopt_compression"}, set()),
    "all": (["--web", "--meshopt", "--quantize", "--textures", "avif", "--max-texture", "32", "--lod", "0.5,0.25"],
            {"EXT_meshopt_compression", "KHR_mesh_quantization", "EXT_texture_avif"}, set()),
}


def texprep(*args, cwd):
    return subprocess.run([sys.executable, "-m", "texprep", *map(str, args)], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


def doc_of(path):
    raw = path.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    return json.loads(raw[20:20 + n])


def clean(report, doc):
    """Validator problems, less the two it raises at every AVIF image (it predates EXT_texture_avif;
    tests/test_web_output.py's rule)."""
    avif = {f"/images/{i}" for i, im in enumerate(doc.get("images", [])) if im.get("mimeType") == "image/avif"}
    return [m for m in problems(report) if not (m["pointer"].removesuffix("/mimeType") in avif
                                                and m["code"] in ("VALUE_NOT_IN_LIST", "IMAGE_UNRECOGNIZED_FORMAT"))]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    import trimesh

    root = tmp_path_factory.mktemp("webflags")
    trimesh.creation.torus(1.0, 0.3, major_sections=32, minor_sections=16).export(root / "torus.obj")
    write_sample_pack(root / "pack", size=64, normal="gl")
    return root


@pytest.fixture(scope="module")
def unwrapped(inputs):
    """Each case's `texprep unwrap ... --json` summary and the glb it wrote."""
    out = {}
    for key, (args, _, _) in UNWRAP_CASES.items():
        proc = texprep("unwrap", "torus.obj", "--method", "box", "--pack", "pack", *args, "-o", f"{key}.glb",
                       "--json", cwd=inputs)
        assert proc.returncode == 0, (key, proc.stderr)
        out[key] = (inputs / f"{key}.glb", json.loads(proc.stdout))
    return out


def check_read_back(glb, summary_web, cwd):
    """Validator aside: texprep reads the file (every triangle) and renders it (not blank)."""
    assert load_mesh(glb).n_faces == summary_web["geometry"]["triangles"]
    png = glb.with_suffix(".png")
    proc = texprep("render", glb, "-o", png, "--size", "64", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    pixels = np.asarray(Image.open(png).convert("L"), dtype=float)
    assert pixels.std() > 5  # the model is drawn, not an empty frame


@pytest.mark.slow
def test_unwrap_web_flags_alone_and_together_are_validator_clean(unwrapped):
    keys = list(unwrapped)
    for key, report in zip(keys, validate_many([unwrapped[k][0] for k in keys]), strict=True):
        glb, summary = unwrapped[key]
        doc = doc_of(glb)
        assert report["issues"]["numErrors"] == 0 and clean(report, doc) == [], (key, report["issues"]["messages"][:5])
        _, required, absent = UNWRAP_CASES[key]
        assert required <= set(doc.get("extensionsRequired", ())), key
        assert not absent & set(doc.get("extensionsUsed", ())), key
        assert glb_record(glb)[0]["command"] == "export.web"  # the web glb is the output, stamped
        assert summary["stages"][-1] == "export.web" and "export.glb" not in summary["stages"]
        assert summary["web"]["bytes"] == summary["bytes"] == glb.stat().st_size
        assert "; web: " in summary["line"]


@pytest.mark.slow
def test_unwrap_web_options_do_what_they_say(unwrapped):
    lod = unwrapped["lod"][1]["web"]["lod"]
    assert [level["ratio"] for level in lod] == [0.5] and 0 < lod[0]["triangles"] < unwrapped["lod"][1]["triangles"]
    assert [level["ratio"] for level in unwrapped["all"][1]["web"]["lod"]] == [0.5, 0.25]
    assert "MSFT_lod" in doc_of(unwrapped["lod"][0]).get("extensionsUsed", ())
    textures = unwrapped["max_texture"][1]["web"]["textures"]
    assert textures and all(max(t["after"]) <= 32 < max(t["before"]) for t in textures)
    assert unwrapped["web"][0].stat().st_size < unwrapped["keep"][0].stat().st_size  # WebP is smaller than PNG


@pytest.mark.slow
def test_unwrap_web_outputs_read_back_and_render(unwrapped, inputs):
    for key in ("web", "no_quantize", "avif", "all"):
        glb, summary = unwrapped[key]
        check_read_back(glb, summary["web"], inputs)


@pytest.mark.slow
def test_bake_web_with_every_option_is_clean_and_renders(inputs):
    proc = texprep("bake", "torus.obj", "--pack", "pack", "--max-faces", "20000", "--web", "--textures", "avif",
                   "--max-texture", "32", "--lod", "0.5,0.25", "-o", "b.glb", "--json", cwd=inputs)
    assert proc.returncode == 0, proc.stderr
    summary, glb = json.loads(proc.stdout), inputs / "b.glb"
    assert summary["stages"][-1] == "export.web" and summary["web"]["bytes"] == glb.stat().st_size
    assert [level["ratio"] for level in summary["web"]["lod"]] == [0.5, 0.25]
    assert summary["bake_error"] is not None  # the bake's own figures are still there
    (report,) = validate_many([glb])
    assert report["issues"]["numErrors"] == 0 and clean(report, doc_of(glb)) == [], report["issues"]["messages"][:5]
    assert {"EXT_meshopt_compression", "KHR_mesh_quantization", "EXT_texture_avif"} <= set(doc_of(glb)["extensionsRequired"])
    check_read_back(glb, summary["web"], inputs)
    plain = texprep("bake", "torus.obj", "--pack", "pack", "--max-faces", "20000", "--no-quantize", "-o", "p.glb",
                    cwd=inputs)  # bake's own --quantize / --max-texture alone: the plain glb
    assert plain.returncode == 0, plain.stderr
    assert glb_record(inputs / "p.glb")[0]["command"] == "export.glb"


@pytest.mark.slow
def test_transfer_web_writes_the_web_glb_beside_its_output(inputs, tmp_path):
    src = write_plain(tmp_path)
    args = ("transfer", src, "--no-measure", "--size", "256", "--web", "--max-texture", "64", "--lod", "0.5",
            "-o", "tr.glb", "--json")
    proc = texprep(*args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary, web = json.loads(proc.stdout), tmp_path / "tr.web.glb"
    assert glb_record(tmp_path / "tr.glb")[0]["command"] == "bake.transfer"
    assert glb_record(web)[0]["command"] == "export.web"
    assert summary["web_output"] == "tr.web.glb" and summary["web"]["bytes"] == web.stat().st_size
    assert web.stat().st_size < (tmp_path / "tr.glb").stat().st_size
    (report,) = validate_many([web])
    assert report["issues"]["numErrors"] == 0 and clean(report, doc_of(web)) == [], report["issues"]["messages"][:5]
    check_read_back(web, summary["web"], tmp_path)
    again = texprep(*args, cwd=tmp_path)  # both files are texprep's own: a rerun replaces them
    assert again.returncode == 0, again.stderr


def test_the_stage_lists_end_in_export_web_with_the_options():
    web = WebOptions(textures="avif", lod=(0.5,))
    stages = unwrap_stages("m.obj", "o.glb", uv_options("box"), web=web)
    assert stages[-1].name == "export.web" and [s.name for s in stages].count("export.glb") == 0
    assert stages[-1].options.textures == "avif" and stages[-1].options.lod == (0.5,)
    assert stages[-1].options.name == "o.glb"
    assert unwrap_stages("m.obj", "o.glb", uv_options("box"))[-1].name == "export.glb"


def test_web_flags_turn_the_web_output_on_and_check_their_values():
    assert flags.web_options(False) is None
    assert flags.web_options(True) == WebOptions()
    assert flags.web_options(False, textures="avif") == WebOptions(textures="avif")
    assert flags.web_options(False, lod="0.5,0.25").lod == (0.5, 0.25)
    assert flags.web_options(False, meshopt=False) == WebOptions(meshopt=False)
    assert flags.web_options(False, quantize=False) == WebOptions(quantize=False)  # unwrap / transfer: web's own
    assert flags.web_options(False, own=False, quantize=True, max_texture=2048) is None  # bake's glb flags alone
    assert flags.web_options(True, own=False, quantize=False, max_texture=2048) == WebOptions(quantize=False, max_texture=2048)
    with pytest.raises(InputError, match="textures"):
        flags.web_options(True, textures="gif")
    with pytest.raises(InputError, match="lod"):
        flags.web_options(True, lod="0.25,0.5")


def test_export_web_refuses_an_unknown_source():
    with pytest.raises(InputError, match="source"):
        registry.make("export.web", source="elsewhere")
