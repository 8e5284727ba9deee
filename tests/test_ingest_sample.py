"""The procedural sample pack: deterministic, and ingest undoes its DirectX normal exactly."""

from __future__ import annotations

import zipfile

import numpy as np

from texprep.ingest import ingest_pack, load_pack
from texprep.ingest.hashing import sha256_file
from texprep.ingest.imageio import read
from texprep.samples import gl_normal, sample_height, write_sample_pack


def test_sample_pack_is_deterministic(tmp_path):
    a, b = write_sample_pack(tmp_path / "a"), write_sample_pack(tmp_path / "b")
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir()) and len(names) == 6
    assert all(sha256_file(a / n) == sha256_file(b / n) for n in names)
    assert read(a / "sample_tiles_disp_256px.png")[1].bit_depth == 16


def test_sample_ingest_flips_dx_and_packs_lossless(tmp_path):
    pack = write_sample_pack(tmp_path / "p", normal="dx", albedo_format="png")
    out = ingest_pack(pack, tmp_path / "o", tile_size_m=0.5)
    assert out.manifest["maps"]["normal"]["source_convention"] == "dx"
    truth = gl_normal(sample_height(256))
    assert np.array_equal(read(out.maps["normal"].path)[0], truth)
    arm = read(out.maps["arm"].path)[0]
    for i, m in enumerate(("ao", "rough", "metal")):  # lossless sources: exact
        assert np.array_equal(arm[..., i], read(pack / f"sample_tiles_{m}_256px.png")[0][..., 0])
    assert out.maps["albedo"].path.suffix == ".png" and out.tile_size_m == 0.5
    assert out.manifest["tile_size_m"] == 0.5


def test_zip_pack_matches_folder(tmp_path):
    pack = write_sample_pack(tmp_path / "p", normal="gl")
    zpath = tmp_path / "sample.zip"
    with zipfile.ZipFile(zpath, "w") as zf:
        for f in sorted(pack.iterdir()):
            zf.write(f, f"sample/{f.name}")
        zf.writestr("sample/readme.txt", "hello")
    plan = load_pack(zpath)
    assert plan.maps["normal"].path is None and plan.maps["normal"].source.endswith("sample_tiles_nor_gl_256px.png")
    assert {"file": "sample/readme.txt", "reason": "name not recognised as a texture map"} in plan.manifest["ignored"]
    from_zip = ingest_pack(plan, tmp_path / "oz")
    from_dir = ingest_pack(pack, tmp_path / "od")
    assert {r: m.sha256 for r, m in from_zip.maps.items()} == {r: m.sha256 for r, m in from_dir.maps.items()}


def test_ingest_stage_checks_options_up_front_and_attaches_the_pack(tmp_path):
    import pytest

    from texprep import registry
    from texprep.context import RunContext
    from texprep.errors import InputError
    from texprep.samples.packs import write_sample_pack

    raw = write_sample_pack(tmp_path / "raw", size=64)
    with pytest.raises(InputError, match="normal_convention must be one of"):
        registry.make("material.ingest", pack=raw, normal_convention="yx")
    stage = registry.make("material.ingest", pack=tmp_path / "missing")
    assert not (tmp_path / "out").exists()  # nothing ran yet
    with pytest.raises(InputError, match="not found"):
        registry.run([registry.make("load", sample="capsule"), stage], None, RunContext(out_dir=tmp_path / "out"))
    stages = [registry.make("load", sample="capsule"), registry.make("material.ingest", pack=raw, tile_size_m=0.5),
              registry.make("uv.box"), registry.make("tangents")]
    asset = registry.run(stages, None, RunContext(out_dir=tmp_path / "out"))
    assert asset.material is not None and {"albedo", "normal", "arm"} <= set(asset.material.maps)
    assert asset.material.tile_size_m == 0.5 and asset.mesh.tangents is not None
    assert asset.uv.options.tile_size is None  # taken from the pack: 0.5 m per tile
    half = registry.run([registry.make("load", sample="capsule"), registry.make("uv.box", tile_size=0.5)]).mesh
    assert np.allclose(asset.mesh.uvs[asset.mesh.indices], half.uvs[half.indices])
    assert list((tmp_path / "out" / ".texprep-cache" / "packs").glob("*/material.json"))
