"""Pack files whose names are not UTF-8 (any bytes are a valid Linux file name): read, ingested,
baked and hashed by a batch like any other, never ``internal: TypeError`` (issue 22, B14)."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from texprep.batch.hashing import content_hash, file_sha256
from texprep.ingest import imageio, ingest_pack, load_pack

PREFIX = b"m\xff\xfe"


@pytest.fixture
def byte_pack(data_dir, tmp_path) -> Path:
    """metal_plate with every file renamed m\\xff\\xfe_<role>_1k.<ext>."""
    pack = tmp_path / "pack"
    pack.mkdir()
    for f in sorted((data_dir / "textures" / "metal_plate").iterdir()):
        shutil.copy(f, os.fsencode(pack) + b"/" + PREFIX + os.fsencode(f.name[len("metal_plate"):]))
    return pack


def test_an_image_with_a_byte_name_reads_as_the_same_image(data_dir, byte_pack):
    src = data_dir / "textures" / "metal_plate" / "metal_plate_rough_1k.jpg"
    named = Path(os.fsdecode(os.fsencode(byte_pack) + b"/" + PREFIX + b"_rough_1k.jpg"))
    links = set(Path(tempfile.gettempdir()).glob("texprep-name-*"))
    a, info = imageio.read(named)
    assert np.array_equal(a, imageio.read(src)[0]) and info.format == "jpeg"
    assert set(Path(tempfile.gettempdir()).glob("texprep-name-*")) <= links  # the temporary UTF-8 link is gone


def test_a_pack_of_byte_named_files_ingests(byte_pack, tmp_path):
    assert sorted(load_pack(byte_pack).maps) == ["ao", "displacement", "metalness", "normal", "roughness"]
    out = ingest_pack(byte_pack, tmp_path / "out")
    assert {"normal", "roughness", "displacement"} <= set(out.maps)
    assert all(m.path.is_file() and m.path.name.encode("utf-8") for m in out.maps.values())  # outputs: UTF-8 names


def test_a_batch_hashes_a_byte_named_pack_and_keeps_the_hash_of_utf8_names(data_dir, byte_pack):
    assert content_hash(byte_pack)["files"] == 5
    plain = data_dir / "textures" / "metal_plate"
    digest = hashlib.sha256()
    for f in sorted(plain.iterdir()):  # the formula resumes rely on, unchanged for UTF-8 names
        digest.update(f"{f.name}\0{file_sha256(f)}\n".encode())
    assert content_hash(plain)["sha256"] == digest.hexdigest()


@pytest.mark.slow
def test_bake_with_a_byte_named_pack(data_dir, byte_pack, tmp_path):
    out = tmp_path / "b.glb"
    res = subprocess.run([sys.executable, "-m", "texprep", "bake", str(data_dir / "models" / "suzanne.obj"), "--pack",
                          str(byte_pack), "--method", "spherical", "--subdivide", "1", "-o", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert out.stat().st_size > 1000
