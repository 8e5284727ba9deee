"""Ingest every real pack in the shared data and check the outputs against the sources."""

from __future__ import annotations

import json

import numpy as np
import pytest

from texprep.ingest import MANIFEST_NAME, ingest_pack, load_pack
from texprep.ingest.hashing import sha256_file
from texprep.ingest.imageio import probe, read
from texprep.ownership import RECORD

PACKS = {
    "denim_fabric": {"albedo", "normal", "arm", "displacement", "roughness"},
    "wood_cabinet_worn_long": {"albedo", "normal", "arm", "displacement", "roughness"},
    "metal_plate": {"normal", "arm", "displacement", "roughness", "metalness", "ao"},
    "metal_plate_02": {"albedo", "normal", "arm", "roughness"},
    "Chainmail004_1K": {"albedo", "normal", "arm", "displacement", "roughness", "metalness", "opacity", "id"},
}


@pytest.fixture(scope="session")
def ingested(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ingested")
    return {n: ingest_pack(data_dir / "textures" / n, out / n) for n in PACKS}


def src(data_dir, pack, name):
    return read(data_dir / "textures" / pack / name)[0]


def px(m):
    return read(m.path)[0]


@pytest.mark.parametrize("name", sorted(PACKS))
def test_roles_and_manifest(ingested, name):
    pack = ingested[name]
    assert set(pack.maps) == PACKS[name]
    assert pack.manifest["status"] == "written"
    on_disk = json.loads((pack.root / MANIFEST_NAME).read_text())
    assert "status" not in on_disk and on_disk["fingerprint"] == pack.manifest["fingerprint"]
    for role, m in pack.maps.items():
        assert m.path.is_file() and m.path.name.startswith(f"{pack.name}_{role}")
        info = probe(m.path)  # the manifest's facts are the file's facts
        assert (info.width, info.height, info.bit_depth) == (m.width, m.height, m.bit_depth)
        assert sha256_file(m.path) == m.sha256 == on_disk["maps"][role]["sha256"]
        for s in on_disk["maps"][role]["sources"]:
            assert sha256_file(ingested[name].manifest["source"]["path"] + "/" + s["file"]) == s["sha256"]
    assert pack.maps["normal"].normal_convention == "gl"
    assert pack.maps["arm"].colorspace == "linear" and pack.maps["normal"].colorspace == "linear"
    if "albedo" in pack.maps:
        assert pack.maps["albedo"].colorspace == "srgb"
    assert {p.name for p in pack.root.iterdir()} == {m.path.name for m in pack.maps.values()} | {MANIFEST_NAME, RECORD}


def test_non_square_and_16bit(ingested, data_dir):
    wood = ingested["wood_cabinet_worn_long"]
    assert wood.resolution == (1024, 512)
    assert all((m.width, m.height) == (1024, 512) for m in wood.maps.values())
    disp = wood.maps["displacement"]
    assert disp.bit_depth == 16 and disp.channels == 1
    d = px(disp)
    assert d.dtype == np.uint16
    assert np.array_equal(d[..., 0], src(data_dir, "wood_cabinet_worn_long", "wood_cabinet_worn_long_disp_1k.png")[..., 0])
    rough = wood.maps["roughness"]  # the separate 16-bit rough keeps its depth
    assert rough.bit_depth == 16 and px(rough).dtype == np.uint16


def test_existing_arm_passes_through_beside_separate_rough(ingested, data_dir):
    wood = ingested["wood_cabinet_worn_long"]
    arm_src = data_dir / "textures/wood_cabinet_worn_long/wood_cabinet_worn_long_arm_1k.jpg"
    assert wood.maps["arm"].sha256 == sha256_file(arm_src)
    assert any("ARM passed through" in n and "roughness" in n for n in wood.manifest["notes"])
    # the two roughness sources agree within JPEG tolerance (same asset, different encodings)
    g = px(wood.maps["arm"])[..., 1].astype(int)
    r8 = (px(wood.maps["roughness"])[..., 0].astype(int) * 255 + 32767) // 65535
    assert np.abs(g - r8).mean() < 4


def test_arm_channels_equal_sources(ingested, data_dir):
    arm = px(ingested["metal_plate"].maps["arm"])
    for i, m in enumerate(("ao", "rough", "metal")):
        assert np.array_equal(arm[..., i], src(data_dir, "metal_plate", f"metal_plate_{m}_1k.jpg")[..., 0])
    denim = ingested["denim_fabric"]
    arm = px(denim.maps["arm"])
    assert (arm[..., 0] == 255).all() and (arm[..., 2] == 0).all()  # AO 1.0, metal 0.0 defaults
    assert np.array_equal(arm[..., 1], src(data_dir, "denim_fabric", "denim_fabric_rough_1k.jpg")[..., 0])
    assert denim.manifest["maps"]["arm"]["defaults"] == {"ao": 1.0, "metalness": 0.0}


def test_metal_plate_without_diffuse(ingested):
    mp = ingested["metal_plate"]
    assert "albedo" not in mp.maps and "albedo" in mp.manifest["missing"]
    assert mp.manifest["defaults"]["albedo"] == [1.0, 1.0, 1.0, 1.0]
    assert px(mp.maps["displacement"]).dtype == np.uint16


def test_old_ambientcg_normal_is_flipped_from_directx(ingested, data_dir):
    cm = ingested["Chainmail004_1K"]
    entry = cm.manifest["maps"]["normal"]
    assert entry["source_convention"] == "dx" and entry["normal_convention"] == "gl"
    n_src = src(data_dir, "Chainmail004_1K", "Chainmail004_1K_Normal.jpg")
    n_out = px(cm.maps["normal"])
    assert np.array_equal(n_out[..., 1], 255 - n_src[..., 1])
    assert np.array_equal(n_out[..., [0, 2]], n_src[..., [0, 2]])
    # 8-bit JPEG displacement is widened to 16-bit exactly (v * 257)
    d = px(cm.maps["displacement"])
    assert d.dtype == np.uint16
    assert np.array_equal(d[..., 0], src(data_dir, "Chainmail004_1K", "Chainmail004_1K_Displacement.jpg")[..., 0].astype(np.uint16) * 257)


def test_gl_normal_png_16bit_becomes_8bit_gl(ingested, data_dir):
    n_src = src(data_dir, "denim_fabric", "denim_fabric_nor_gl_1k.png")
    assert n_src.dtype == np.uint16  # the name says nothing of depth: the header does
    out = px(ingested["denim_fabric"].maps["normal"])
    assert out.dtype == np.uint8 and out.shape[2] == 3
    want = (n_src.astype(np.uint32) * 255 + 32767) // 65535
    assert np.array_equal(out, want.astype(np.uint8))


def test_override_convention_and_rerun_noop(ingested, data_dir, tmp_path):
    pack = data_dir / "textures" / "metal_plate_02"
    forced = ingest_pack(pack, tmp_path / "o", normal_convention="dx")
    gl = px(ingested["metal_plate_02"].maps["normal"])
    assert np.array_equal(px(forced.maps["normal"])[..., 1], 255 - gl[..., 1])
    mtime = (tmp_path / "o" / MANIFEST_NAME).stat().st_mtime_ns
    again = ingest_pack(pack, tmp_path / "o", normal_convention="dx")
    assert again.manifest["status"] == "unchanged"
    assert (tmp_path / "o" / MANIFEST_NAME).stat().st_mtime_ns == mtime
    changed = ingest_pack(pack, tmp_path / "o", tile_size_m=2.0)  # other options: rewritten
    assert changed.manifest["status"] == "written" and changed.tile_size_m == 2.0


def test_load_pack_raw_and_ingested(ingested, data_dir):
    raw = load_pack(data_dir / "textures" / "Chainmail004_1K")
    assert raw.maps["normal"].path.name == "Chainmail004_1K_Normal.jpg"
    assert raw.maps["normal"].normal_convention == "dx"
    assert raw.maps["albedo"].colorspace == "srgb" and raw.resolution == (1024, 1024)
    done = load_pack(ingested["Chainmail004_1K"].root)
    assert list(done.maps)[:4] == ["albedo", "normal", "arm", "displacement"]
    assert done.maps["arm"].path == ingested["Chainmail004_1K"].maps["arm"].path
