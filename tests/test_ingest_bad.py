"""Bad input: each case is one InputError naming the file, and nothing is written."""

from __future__ import annotations

import struct
import subprocess
import sys
import zipfile
import zlib

import pytest
from typer.testing import CliRunner

from texprep.cli import app
from texprep.errors import InputError
from texprep.ingest import ingest_pack, load_pack
from texprep.samples import write_sample_pack


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def bomb_png(path, width=100_000, height=100_000):
    """A tiny, valid-looking PNG whose header claims 10^10 pixels."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    data = zlib.compress(b"\x00" * 64)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", data) + _png_chunk(b"IEND", b""))
    return path


def _truncate(path, keep=0.5):
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.fixture
def sample(tmp_path):
    return write_sample_pack(tmp_path / "pack")


def case_empty(tmp_path, sample):
    (tmp_path / "empty").mkdir()
    return tmp_path / "empty", "empty"


def case_unrecognised(tmp_path, sample):
    d = tmp_path / "junk"
    d.mkdir()
    (d / "readme.txt").write_text("x")
    (d / "preview.png").write_bytes((sample / "sample_tiles_ao_256px.png").read_bytes())
    return d, "no texture map recognised"


def case_truncated_png(tmp_path, sample):
    _truncate(sample / "sample_tiles_disp_256px.png")
    return sample, "sample_tiles_disp_256px.png.*truncated PNG"


def case_truncated_jpeg(tmp_path, sample):
    _truncate(sample / "sample_tiles_diff_256px.jpg", 0.6)
    return sample, "sample_tiles_diff_256px.jpg.*truncated JPEG"


def case_garbage(tmp_path, sample):
    (sample / "sample_tiles_rough_256px.png").write_bytes(b"not a png at all" * 10)
    return sample, "sample_tiles_rough_256px.png.*cannot read image header"


def case_bomb(tmp_path, sample):
    bomb_png(sample / "sample_tiles_ao_256px.png")
    return sample, "sample_tiles_ao_256px.png.*(over the limit|malicious header)"


def case_zip_slip(tmp_path, sample):
    z = tmp_path / "slip.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.write(sample / "sample_tiles_ao_256px.png", "ok/sample_tiles_ao_256px.png")
        zf.writestr("../../evil_diff_1k.png", b"x")
    return z, r"slip.zip.*unsafe entry name '\.\./\.\./evil_diff_1k.png'"


def case_zip_absolute(tmp_path, sample):
    z = tmp_path / "abs.zip"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr(zipfile.ZipInfo("/etc/evil_diff_1k.png"), b"x")
    return z, "abs.zip.*unsafe entry name '/etc/evil_diff_1k.png'"


def _zip_of(tmp_path, sample, broken: str, data: bytes):
    z = tmp_path / "z.zip"
    with zipfile.ZipFile(z, "w") as zf:
        for f in sorted(sample.iterdir()):
            zf.writestr(broken if f.name == broken else f.name, data if f.name == broken else f.read_bytes())
    return z


def case_zip_corrupt_member(tmp_path, sample):
    # issue 22 B15: reported as its temporary file (texprep-zip-XXXX/00001.png), not the member
    z = _zip_of(tmp_path, sample, "sample_tiles_rough_256px.png", b"\x89PNG\r\n\x1a\n" + b"garbage" * 10)
    return z, r"^[^ ]*z\.zip:sample_tiles_rough_256px\.png: cannot read image header"


def case_zip_truncated_member(tmp_path, sample):
    data = (sample / "sample_tiles_disp_256px.png").read_bytes()
    z = _zip_of(tmp_path, sample, "sample_tiles_disp_256px.png", data[: len(data) // 2])
    return z, r"^[^ ]*z\.zip:sample_tiles_disp_256px\.png: truncated PNG"


def case_ambiguous(tmp_path, sample):
    (sample / "sample_tiles_roughness_256px.png").write_bytes((sample / "sample_tiles_rough_256px.png").read_bytes())
    return sample, "no rule to choose"


def case_not_a_pack(tmp_path, sample):
    f = tmp_path / "notes.txt"
    f.write_text("hi")
    return f, "not a folder or a .zip"


CASES = [case_empty, case_unrecognised, case_truncated_png, case_truncated_jpeg, case_garbage,
         case_bomb, case_zip_slip, case_zip_absolute, case_zip_corrupt_member, case_zip_truncated_member,
         case_ambiguous, case_not_a_pack]


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.__name__[5:])
def test_bad_input_raises_and_writes_nothing(case, tmp_path, sample):
    pack, pattern = case(tmp_path, sample)
    out = tmp_path / "out"
    with pytest.raises(InputError, match=pattern) as info:
        ingest_pack(pack, out)
    assert "texprep-zip-" not in str(info.value)  # never a temporary file's name
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]  # no temp left over


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.__name__[5:])
def test_cli_bad_input_one_line_exit_2(case, tmp_path, sample):
    pack, _ = case(tmp_path, sample)
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["ingest", str(pack), "-o", str(out)])
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in r.stderr
    assert not out.exists()


def test_pixel_limit_is_configurable(sample):
    with pytest.raises(InputError, match="over the limit of 10000"):
        load_pack(sample, max_pixels=100 * 100)
    assert load_pack(sample, max_pixels=256 * 256).resolution == (256, 256)


def test_subprocess_truncated_png_stderr_is_one_line(tmp_path, sample):
    """libpng prints on fd 2 itself; the real process must still show one line."""
    _truncate(sample / "sample_tiles_nor_dx_256px.png")
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "texprep", "ingest", str(sample), "-o", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "sample_tiles_nor_dx_256px.png" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not out.exists()


def test_subprocess_corrupt_png_data_stderr_is_one_line(tmp_path, sample):
    """A PNG with intact chunks but broken compressed data fails inside libpng."""
    p = sample / "sample_tiles_ao_256px.png"
    data = bytearray(p.read_bytes())
    start = data.index(b"IDAT") + 4
    data[start + 10 : start + 200] = b"\xff" * 190
    p.write_bytes(bytes(data))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "texprep", "ingest", str(sample), "-o", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "sample_tiles_ao_256px.png" in r.stderr, r.stderr
    assert not out.exists()


def test_stderr_fd_restored_after_parallel_failed_reads(tmp_path, sample):
    """The ARM maps decode in threads; the shared fd-2 redirect must end where it began."""
    import os

    before = os.fstat(2)
    p = sample / "sample_tiles_metal_256px.png"
    data = bytearray(p.read_bytes())
    start = data.index(b"IDAT") + 4
    data[start + 10 : start + 200] = b"\xff" * 190
    p.write_bytes(bytes(data))
    for _ in range(3):
        with pytest.raises(InputError, match="sample_tiles_metal_256px.png"):
            ingest_pack(sample, tmp_path / "out")
    after = os.fstat(2)
    assert (before.st_ino, before.st_dev) == (after.st_ino, after.st_dev)
