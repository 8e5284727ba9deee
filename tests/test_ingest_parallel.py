"""Outputs written concurrently: the same files and bytes for every worker count, the memory
budget holding every map in flight at once, errors as one at a time, lossless copies."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from texprep.errors import InputError
from texprep.ingest import MANIFEST_NAME, budget, imageio, ingest_pack
from texprep.ingest.channels import dx_to_gl, to_uint8
from texprep.ingest.hashing import sha256_file
from texprep.ingest.pack import plan_pack
from texprep.ingest.source import open_pack
from texprep.ownership import RECORD, read_record
from texprep.samples.packs import write_sample_pack

PACKS = ("metal_plate", "denim_fabric", "Chainmail004_1K")
TIMEOUT = 120


def _files(folder: Path) -> dict[str, bytes]:
    """Every file's bytes; the ownership record by its file list (its id is random per run)."""
    out = {p.name: p.read_bytes() for p in folder.iterdir() if p.name != RECORD}
    out[RECORD] = json.dumps(read_record(folder)["files"], sort_keys=True).encode()
    return out


@pytest.mark.parametrize("name", PACKS)
def test_every_worker_count_writes_the_same_files_and_bytes(data_dir, tmp_path, name):
    src = data_dir / "textures" / name
    written = {}
    for workers in (1, 2, 3, 2):
        out = tmp_path / f"w{workers}"
        pack = ingest_pack(src, out, workers=workers, force=True)
        assert pack.manifest["status"] == "written"
        written.setdefault(workers, []).append(_files(out))
    first = written[1][0]
    assert len(first) >= 5 and MANIFEST_NAME in first
    for runs in written.values():
        for files in runs:
            assert files == first  # names and bytes, manifest included


def _plan(pack: Path, **kw):
    with open_pack(pack, 1 << 40) as (kind, files):
        return plan_pack(pack, kind, files, **kw)


def test_the_budget_counts_every_map_in_flight(tmp_path):
    pack = write_sample_pack(tmp_path / "pack", size=128, albedo_format="png")
    plan = _plan(pack)
    sizes = sorted((s.nbytes for s in budget.steps(plan, guess=False)), reverse=True)
    assert len(sizes) >= 3 and budget.WORKERS == 2  # this machine has 2 cores
    assert budget.writers(plan) == 2 and plan.peak_memory == sizes[0] + sizes[1]
    tight = _plan(pack, max_memory=sizes[0] + sizes[1])  # two at once fit exactly
    assert budget.writers(tight) == 2 and tight.peak_memory == sizes[0] + sizes[1] <= tight.max_memory
    one = _plan(pack, max_memory=sizes[0] + sizes[1] - 1)  # they do not: one at a time
    assert budget.writers(one) == 1 and one.peak_memory == sizes[0]
    assert budget.writers(_plan(pack, workers=1)) == 1 and _plan(pack, workers=1).peak_memory == sizes[0]
    assert budget.writers(_plan(pack, workers=3)) == 3
    assert _plan(pack, workers=3).peak_memory == sum(sizes[:3])
    with pytest.raises(InputError, match="over max_memory"):
        _plan(pack, max_memory=sizes[0] - 1)  # one step alone over the budget: refused up front
    with pytest.raises(InputError, match="workers must be a positive number"):
        _plan(pack, workers=0)
    a, b = tmp_path / "a", tmp_path / "b"  # the sequential fallback writes the same bytes
    ingest_pack(pack, a, max_memory=sizes[0] + sizes[1] - 1)
    ingest_pack(pack, b)
    assert _files(a) == _files(b)


MEASURE = r"""
import json, sys
from texprep.ingest import ingest_pack
def status(key):  # VmHWM, unlike ru_maxrss, is not inherited from the forking pytest process
    return next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith(key))
base = status("VmRSS")
pack = ingest_pack(sys.argv[1], sys.argv[2], workers=int(sys.argv[3]))
print(json.dumps({"measured": status("VmHWM") - base}))
"""


@pytest.mark.slow
def test_two_heavy_maps_at_once_stay_inside_the_estimate(tmp_path):
    # two re-encodes in flight together: the real peak of a fresh process is bounded by the sum
    rng = np.random.default_rng(1)
    n = 1024
    pack = tmp_path / "pack"
    pack.mkdir()
    imageio.write(pack / "x_albedo.png", rng.integers(0, 65535, (n, n, 4), dtype=np.uint16), compression=1)
    imageio.write(pack / "x_normal_gl.png", rng.integers(0, 65535, (n, n, 4), dtype=np.uint16), compression=1)
    for workers in (2, 1):
        estimate = _plan(pack, workers=workers).peak_memory
        res = subprocess.run([sys.executable, "-c", MEASURE, str(pack), str(tmp_path / f"o{workers}"), str(workers)],
                             capture_output=True, text=True, timeout=TIMEOUT)
        assert res.returncode == 0, res.stderr
        measured = json.loads(res.stdout)["measured"]
        assert measured <= estimate, (workers, measured, estimate)
        assert estimate < 4 * measured, (workers, measured, estimate)
    assert _files(tmp_path / "o1") == _files(tmp_path / "o2")


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _junk_png(path: Path) -> Path:
    """A 64x64 grey PNG with a sound chunk structure and undecodable pixel data."""
    ihdr = struct.pack(">IIBBBBB", 64, 64, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", b"\x78\x01" + b"\xff" * 512)
                     + _chunk(b"IEND", b""))
    return path


@pytest.mark.parametrize("workers", [1, 2])
def test_the_first_bad_map_in_manifest_order_is_the_one_reported(tmp_path, workers):
    pack = write_sample_pack(tmp_path / "pack", size=64, albedo_format="png")
    for role in ("diff", "rough"):  # the albedo comes first in the manifest, roughness later
        _junk_png(pack / f"sample_tiles_{role}_64px.png")
    out = tmp_path / "out"
    for _ in range(3):
        with pytest.raises(InputError, match="cannot decode image") as err:
            ingest_pack(pack, out, workers=workers)
        assert "sample_tiles_diff_64px.png" in str(err.value) and "rough" not in str(err.value)
        assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["pack"]  # nothing half-written


def test_gl_normal_and_16bit_grey_displacement_are_copied_byte_for_byte(data_dir, tmp_path):
    src = data_dir / "textures" / "metal_plate"
    pack = ingest_pack(src, tmp_path / "o")
    entry = pack.manifest["maps"]
    for role, name in (("normal", "metal_plate_nor_gl_1k.jpg"), ("displacement", "metal_plate_disp_1k.png")):
        out = pack.maps[role]
        assert entry[role]["operation"] == "copied unchanged"
        assert out.path.read_bytes() == (src / name).read_bytes()
        assert out.sha256 == sha256_file(out.path) == entry[role]["sources"][0]["sha256"]
        info = imageio.probe(out.path)  # the manifest's facts are the copy's own
        assert (info.width, info.height, info.channels, info.bit_depth) == (out.width, out.height, out.channels,
                                                                             out.bit_depth)
    assert pack.maps["normal"].path.suffix == ".jpg" and entry["normal"]["source_convention"] == "gl"
    disp = imageio.read(pack.maps["displacement"].path)[0]
    assert disp.dtype == np.uint16 and disp.shape[2] == 1


def test_what_is_not_already_the_output_is_still_converted(data_dir, tmp_path):
    # a 16-bit normal is rounded to 8 bits, a DirectX one flipped, an 8-bit height widened
    denim = ingest_pack(data_dir / "textures" / "denim_fabric", tmp_path / "denim")
    n16 = imageio.read(data_dir / "textures" / "denim_fabric" / "denim_fabric_nor_gl_1k.png", channels=3)[0]
    assert denim.maps["normal"].path.suffix == ".png" and denim.maps["normal"].bit_depth == 8
    assert np.array_equal(imageio.read(denim.maps["normal"].path)[0], to_uint8(n16))
    pack = write_sample_pack(tmp_path / "pack", size=64, normal="dx")
    dx = ingest_pack(pack, tmp_path / "dx")
    src = imageio.read(pack / "sample_tiles_nor_dx_64px.png", channels=3)[0]
    assert dx.manifest["maps"]["normal"]["operation"].endswith("green inverted (DirectX to OpenGL)")
    assert np.array_equal(imageio.read(dx.maps["normal"].path)[0], dx_to_gl(src))
    assert dx.manifest["maps"]["displacement"]["operation"] == "copied unchanged"  # the sample's is 16-bit
    grey8 = tmp_path / "grey8"
    grey8.mkdir()
    h = np.arange(64 * 64, dtype=np.uint16).reshape(64, 64, 1) % 256
    imageio.write(grey8 / "x_disp.png", h.astype(np.uint8))
    widened = ingest_pack(grey8, tmp_path / "w")
    assert widened.manifest["maps"]["displacement"]["operation"] == "channel 0 as 16-bit PNG (from 8-bit)"
    assert np.array_equal(imageio.read(widened.maps["displacement"].path)[0], h * 257)


def test_16_to_8_bit_rounding_is_round_half_up_of_v_255_over_65535_for_every_value():
    v = np.arange(65536, dtype=np.uint16).reshape(256, 256, 1)
    want = np.floor(v.astype(np.float64) * 255.0 / 65535.0 + 0.5).astype(np.uint8)
    got = to_uint8(v)
    assert got.dtype == np.uint8 and got.shape == v.shape and np.array_equal(got, want)
    assert np.array_equal(to_uint8(v[::-1, ::3]), want[::-1, ::3])  # strided views too
