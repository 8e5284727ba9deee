"""The choice rule when several files claim one role (see docs/ingest.md)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from texprep.errors import InputError
from texprep.ingest import imageio, ingest_pack, load_pack
from texprep.samples import write_sample_pack
from texprep.samples.packs import _write_jpeg


def test_lossless_beats_jpeg_and_gl_beats_dx(tmp_path):
    p = write_sample_pack(tmp_path / "p", normal="dx")
    write_sample_pack(tmp_path / "g", normal="gl")
    shutil.copy(tmp_path / "g" / "sample_tiles_nor_gl_256px.png", p)
    rough = imageio.read(p / "sample_tiles_rough_256px.png")[0]
    _write_jpeg(p / "sample_tiles_rough_256px.jpg", np.repeat(rough, 3, axis=2))  # lossy copy
    pack = load_pack(p)
    assert pack.maps["roughness"].path.suffix == ".png"
    assert pack.maps["normal"].path.name == "sample_tiles_nor_gl_256px.png"
    left = {d["file"]: d["reason"] for d in pack.manifest["left_out"]}
    assert "lossless beats lossy" in left["sample_tiles_rough_256px.jpg"]
    assert "OpenGL" in left["sample_tiles_nor_dx_256px.png"]


def test_two_resolutions_need_res(tmp_path):
    p = write_sample_pack(tmp_path / "p", size=256)
    write_sample_pack(tmp_path / "p", size=128)
    with pytest.raises(InputError, match="several resolutions.*pick one with res$"):
        load_pack(p)
    small = ingest_pack(load_pack(p, res="128"), tmp_path / "o")  # the plan keeps its --res
    assert small.resolution == (128, 128)
    assert all(m.width == 128 for m in small.maps.values())
    assert any("is not --res 128" in d["reason"] for d in small.manifest["left_out"])
    with pytest.raises(InputError, match="no map at res"):
        load_pack(p, res="4k")


def test_two_files_one_role_without_rule(tmp_path):
    p = write_sample_pack(tmp_path / "p", albedo_format="png")
    shutil.copy(p / "sample_tiles_diff_256px.png", p / "sample_tiles_col_256px.png")
    with pytest.raises(InputError, match="no rule to choose") as exc:
        load_pack(p)
    assert "sample_tiles_col_256px.png" in str(exc.value) and "sample_tiles_diff_256px.png" in str(exc.value)


def test_several_materials_in_one_folder(tmp_path):
    p = write_sample_pack(tmp_path / "p")
    write_sample_pack(tmp_path / "p", name="other")
    with pytest.raises(InputError, match="several materials"):
        load_pack(p)
