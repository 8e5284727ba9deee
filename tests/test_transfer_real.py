"""Texture transfer on the shared real assets (TEXPREP_DATA): validator-clean glbs whose pbr
renders match the source at SSIM >= 0.97 on every one of 6 views and normals renders at >= 0.95,
multi-material assets as one material, texel density evened out. Slow: real data, GL renders."""

from __future__ import annotations

import pytest
from gltf_validator import problems, validate_many

from texprep.gltf.read import read_document
from texprep.transfer import TransferOptions
from texprep.transfer.job import transfer_file

pytestmark = pytest.mark.slow

ASSETS = {
    "helmet": "gltf-reference/DamagedHelmet.glb",
    "truck": "gltf-reference/CesiumMilkTruck.glb",
    "sphere": "gltf-reference/blender_io_01_textured_sphere/01_textured_sphere.gltf",
    "suzanne": "gltf-reference/blender_io_02_suzanne/02_suzanne.gltf",
    "crowbar": "models/polyhaven/crowbar_01/crowbar_01_1k.gltf",
    "chest": "models/polyhaven/metal_tool_chest/metal_tool_chest_1k.gltf",
}
# the atlas at the source's own median density, capped lower than the command's 2048 to keep
# the suite short; the truck's 2048 source texture needs its full density to keep 0.97
MAX_SIZE = {"truck": 2048}
# the truck's source texture has no gutters (its islands sit on white): a 256-pixel render reads
# mip 3 of it, where white bleeds into every island's border, which the transfer's filled gutters
# rightly do not reproduce; at the command's 384 pixels the old renders bleed less
MEASURE_SIZE = {"truck": 384}


@pytest.fixture(scope="module")
def transferred(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("transfer")
    results = {}
    for name, rel in ASSETS.items():
        opts = TransferOptions(method="atlas", max_size=MAX_SIZE.get(name, 1024), measure_size=MEASURE_SIZE.get(name, 256))
        results[name] = transfer_file(data_dir / rel, out / f"{name}.glb", opts)
    return results


def test_outputs_are_validator_clean(transferred):
    reports = validate_many([s["output"] for s in transferred.values()])
    for name, report in zip(transferred, reports, strict=True):
        assert not problems(report), (name, problems(report)[:5])


@pytest.mark.parametrize("name", sorted(ASSETS))
def test_renders_match_the_source_on_every_view(transferred, name):
    err = transferred[name]["error"]
    pbr = {v: round(x["ssim"], 4) for v, x in err["pbr"]["views"].items()}
    normals = {v: round(x["ssim"], 4) for v, x in err["normals"]["views"].items()}
    assert len(pbr) == 6 and min(pbr.values()) >= 0.97, pbr
    assert min(normals.values()) >= 0.95, normals
    assert err["pbr"]["mean_abs"] < 0.02
    # the seam band is measured on its own pixels, and it is where the error concentrates
    assert all(x["seam_pixels"] > 0 for x in err["pbr"]["views"].values() if x["object_mean_abs"] > 0)


@pytest.mark.parametrize("name", sorted(ASSETS))
def test_one_material_and_even_texel_density(transferred, name):
    s = transferred[name]
    doc, _ = read_document(s["output"])
    assert len(doc["materials"]) == 1 and len(doc["meshes"]) == 1 and len(doc["meshes"][0]["primitives"]) == 1
    assert s["draw_calls"]["after"] == 1
    d = s["error"]["density"]
    assert d["after"]["spread"] < 1.5 and d["after"]["spread"] <= d["before"]["spread"] * 1.1


def test_truck_merges_its_materials(transferred):
    s = transferred["truck"]
    assert s["source_materials"] >= 3 and s["materials"] == 1 and s["draw_calls"]["before"] >= 4
