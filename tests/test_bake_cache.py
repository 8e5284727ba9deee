"""The bake's user pack cache and its two L2 figures (the unwrap's and the displaced surface's)."""

from __future__ import annotations

import shutil

import pytest

from texprep.bake_job import bake_file


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg" / "texprep" / "bake" / "packs"


def test_a_second_bake_reuses_the_ingested_pack_and_writes_the_same_bytes(data_dir, tmp_path, cache):
    model, pack = data_dir / "models/sphere.ply", tmp_path / "pack"
    shutil.copytree(data_dir / "textures/metal_plate", pack)
    first = bake_file(model, tmp_path / "a.glb", pack=pack, method="spherical", subdivide={"level": 1})
    [entry] = list(cache.iterdir())
    stamp = (entry / "material.json").stat().st_mtime_ns
    second = bake_file(model, tmp_path / "b.glb", pack=pack, method="spherical", subdivide={"level": 1})
    assert list(cache.iterdir()) == [entry] and (entry / "material.json").stat().st_mtime_ns == stamp
    assert (tmp_path / "a.glb").stat().st_size == (tmp_path / "b.glb").stat().st_size
    assert first["vertices"] == second["vertices"]
    # an edited pack file is a different pack: ingested again, never served from the old entry
    (pack / "metal_plate_ao_1k.jpg").write_bytes((pack / "metal_plate_rough_1k.jpg").read_bytes())
    bake_file(model, tmp_path / "c.glb", pack=pack, method="spherical", subdivide={"level": 1})
    assert len(list(cache.iterdir())) == 2


def test_l2_of_the_unwrap_is_kept_by_midpoint_subdivision_and_changed_by_relief(data_dir, tmp_path, cache):
    model, pack = data_dir / "models/max-planck.obj", data_dir / "textures/metal_plate"
    flat = bake_file(model, tmp_path / "flat.glb", pack=pack, method="box", subdivide={"level": 1},
                     displace={"scale": 0.0})
    l2 = flat["l2_stretch"]
    assert 1.0 <= l2["unwrap"] < 1.05
    assert l2["displaced"] == pytest.approx(l2["unwrap"], abs=1e-9)  # a flat split moves nothing
    relief = bake_file(model, tmp_path / "relief.glb", pack=pack, method="box", subdivide={"level": 1})
    assert relief["l2_stretch"]["unwrap"] == pytest.approx(l2["unwrap"], abs=1e-12)
    assert relief["l2_stretch"]["displaced"] > l2["unwrap"] + 1e-3  # the relief adds 3D area the UVs lack
    assert "(unwrap)" in relief["line"] and "(displaced surface)" in relief["line"]


def _images(glb):
    """role -> (mimeType, bytes) of the embedded albedo and normal images, found through the material."""
    from texprep.gltf.read import read_document

    doc, bin_chunk = read_document(glb)
    mat = doc["materials"][0]
    slots = {"albedo": mat["pbrMetallicRoughness"].get("baseColorTexture"), "normal": mat.get("normalTexture")}
    out = {}
    for role, info in slots.items():
        image = doc["images"][doc["textures"][info["index"]]["source"]]
        view = doc["bufferViews"][image["bufferView"]]
        out[role] = (image["mimeType"], bytes(bin_chunk[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]))
    return out


@pytest.mark.parametrize("pack_name", ["metal_plate_02", "Chainmail004_1K"])
def test_a_map_the_ingest_only_reencoded_is_embedded_as_its_smaller_source(data_dir, tmp_path, cache, pack_name):
    import io
    import json

    import numpy as np
    from gltf_validator import problems, validate
    from PIL import Image

    from texprep.ingest import imageio

    glb = tmp_path / "s.glb"
    bake_file(data_dir / "models/sphere.ply", glb, pack=data_dir / "textures" / pack_name, method="spherical",
              subdivide={"level": 0})
    assert problems(validate(glb)) == []
    [entry] = list(cache.iterdir())
    manifest = json.loads((entry / "material.json").read_text())
    kinds = set()
    for role, (mime, data) in _images(glb).items():
        info = manifest["maps"][role]
        ingested, _ = imageio.read(entry / info["file"])
        src = data_dir / "textures" / pack_name / info["sources"][0]["file"]
        same = np.array_equal(imageio.read(src, channels=ingested.shape[2])[0], ingested)
        embedded = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
        if info["file"].endswith(".png") and src.suffix == ".jpg" and same:
            # the ingest only re-encoded the JPEG as PNG: the pack's own smaller file goes in
            assert mime == "image/jpeg" and len(data) <= src.stat().st_size < (entry / info["file"]).stat().st_size
        elif info["file"].endswith(".png"):  # the ingest changed the pixels: its PNG goes in
            assert mime == "image/png" and np.array_equal(embedded, ingested[..., :3])
        else:
            assert mime == "image/jpeg"  # a JPEG the ingest copied as it was
        kinds.add((role, mime))
    if pack_name == "metal_plate_02":  # albedo copied, normal JPEG re-encoded as PNG unchanged: both JPEG
        assert kinds == {("albedo", "image/jpeg"), ("normal", "image/jpeg")}
