"""Issue #7, single-file outputs: unwrap never writes over an input or a user's file, errors are one line.

Every test runs the real CLI in a subprocess on real files in tmp_path (docs/safety.md).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from texprep.ownership import glb_record

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


def run(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "texprep", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=300, errors="surrogateescape")


def one_error_line(res: subprocess.CompletedProcess, code: int = 2) -> str:
    """The single stderr line of a failed run (asserts the exit code and the one-line rule)."""
    assert res.returncode == code, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and "internal" not in res.stderr, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    return lines[0]


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def helmet(data_dir, tmp_path) -> Path:
    path = tmp_path / "DamagedHelmet.glb"
    shutil.copyfile(data_dir / "gltf-reference" / "DamagedHelmet.glb", path)
    return path


@pytest.fixture
def tri(tmp_path) -> Path:
    path = tmp_path / "tet.obj"
    path.write_text(TRI)
    return path


def test_unwrap_of_a_glb_without_o_keeps_the_input(helmet):
    before = sha(helmet)
    res = run("unwrap", helmet, "--method", "box")
    assert res.returncode == 0, res.stderr
    assert sha(helmet) == before  # the textured original is untouched
    out = helmet.with_name("DamagedHelmet.texprep.glb")
    record, intact = glb_record(out)
    assert intact and record["command"] == "export.glb"  # the stage that wrote it, whichever road


def test_output_equal_to_the_input_is_refused_even_with_overwrite(helmet, tmp_path):
    before = sha(helmet)
    hard = tmp_path / "hard.glb"
    os.link(helmet, hard)
    soft = tmp_path / "soft.glb"
    soft.symlink_to(helmet)
    for out in (helmet, hard, soft, tmp_path / "." / helmet.name):
        for extra in ((), ("--overwrite",)):
            line = one_error_line(run("unwrap", helmet, "--method", "box", "-o", out, *extra))
            assert str(out) in line and "over an input" in line
    assert sha(helmet) == before


def test_existing_foreign_file_needs_overwrite(data_dir, tri, tmp_path):
    out = tmp_path / "mine.glb"
    shutil.copyfile(data_dir / "gltf-reference" / "BoxTextured.glb", out)
    before = sha(out)
    line = one_error_line(run("unwrap", tri, "-o", out))
    assert str(out) in line and "--overwrite" in line
    assert sha(out) == before
    res = run("unwrap", tri, "-o", out, "--overwrite")
    assert res.returncode == 0, res.stderr
    assert glb_record(out)[1] is True


def test_own_earlier_output_is_replaced_but_not_once_edited(tri, tmp_path):
    out = tmp_path / "tet.glb"
    assert run("unwrap", tri).returncode == 0  # default: MODEL.glb beside the model
    first = sha(out)
    res = run("unwrap", tri, "--method", "box")  # texprep's own: replaced without --overwrite
    assert res.returncode == 0, res.stderr
    assert sha(out) != first and glb_record(out)[1] is True
    data = bytearray(out.read_bytes())
    data[-1] ^= 1  # a user's edit in the BIN chunk: no longer texprep's
    out.write_bytes(bytes(data))
    line = one_error_line(run("unwrap", tri, "--method", "box"))
    assert str(out) in line and "changed" in line
    assert out.read_bytes() == bytes(data)


def test_a_file_that_only_claims_to_be_texprep_s_is_not(tri, tmp_path):
    # the generator string and record alone are not proof: the content hash must match
    out = tmp_path / "fake.glb"
    doc = {"asset": {"version": "2.0", "generator": "texprep 0.1.0",
                     "extras": {"texprep": {"command": "unwrap", "sha256": "ab" * 32}}}}
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    out.write_bytes(b"glTF" + (2).to_bytes(4, "little") + (20 + len(js)).to_bytes(4, "little")
                    + len(js).to_bytes(4, "little") + b"JSON" + js)
    assert glb_record(out)[1] is False
    one_error_line(run("unwrap", tri, "-o", out))


def test_output_is_checked_before_the_work(tmp_path):
    # a model that would fail to load: the output's problem is reported first, before loading
    model = tmp_path / "broken.obj"
    model.write_text("v 0 0 0\nf 1 2 3\n")
    afile = tmp_path / "afile"
    afile.write_text("x")
    t0 = time.perf_counter()
    line = one_error_line(run("unwrap", model, "-o", afile / "out.glb"))
    assert str(afile) in line and "parent is a file" in line
    assert time.perf_counter() - t0 < 60


def test_environment_faults_are_one_line_exit_2_naming_the_users_path(tri, tmp_path):
    (tmp_path / "adir.glb").mkdir()
    (tmp_path / "afile").write_text("x")
    (tmp_path / "loop.glb").symlink_to(tmp_path / "loop.glb")
    cases = {
        tmp_path / "adir.glb": "not a folder",
        tmp_path / "afile" / "x.glb": "parent is a file",
        tmp_path / "loop.glb": "symbolic links",
        tmp_path / ("n" * 300 + ".glb"): "too long",
    }
    for out, why in cases.items():
        line = one_error_line(run("unwrap", tri, "-o", out))
        assert str(out) in line or str(out.parent) in line, line
        assert why in line and ".texprep-" not in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir.glb", "afile", "loop.glb", "tet.obj"]


def test_a_non_utf8_output_name_works_and_prints_one_line(tri, tmp_path):
    out = Path(os.fsdecode(os.fsencode(tmp_path) + b"/caf\xff.glb"))
    res = run("unwrap", tri, "-o", out)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "caf\\xff.glb" in res.stdout
    assert os.path.exists(os.fsencode(tmp_path) + b"/caf\xff.glb")
    line = one_error_line(run("unwrap", tri, "-o", Path(os.fsdecode(os.fsencode(out) + b"/x.glb"))))
    assert "caf\\xff.glb" in line  # an error naming it prints too, escaped


def test_debug_works_after_the_command(tmp_path):
    missing = tmp_path / "nope.obj"
    assert "Traceback" in run("unwrap", missing, "--debug").stderr
    assert "Traceback" in run("--debug", "unwrap", missing).stderr
    one_error_line(run("unwrap", missing))


def test_glb_outputs_get_normal_permissions(tri, tmp_path):
    out = tmp_path / "perm.glb"
    old = os.umask(0o022)
    try:
        res = run("unwrap", tri, "-o", out)
    finally:
        os.umask(old)
    assert res.returncode == 0, res.stderr
    assert out.stat().st_mode & 0o777 == 0o644
