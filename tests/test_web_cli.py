"""`texprep optimize`: one command, the ownership rules of every texprep output, one-line errors."""

from __future__ import annotations

import subprocess
import sys

import pytest
from python_deps import require_package
from web_assets import write_plain, write_web

from texprep.ownership import glb_record

require_package("meshoptimizer")


def optimize(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "texprep", "optimize", *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


@pytest.mark.slow
def test_optimize_writes_a_stamped_smaller_glb_and_replaces_only_its_own(tmp_path):
    src = write_plain(tmp_path)
    out = tmp_path / "out.glb"
    first = optimize(src, "-o", out, "--lod", "0.5")
    assert first.returncode == 0, first.stderr
    assert out.stat().st_size < src.stat().st_size
    rec, intact = glb_record(out)
    assert rec["command"] == "optimize" and intact
    again = optimize(src, "-o", out, "--textures", "avif")  # its own output: replaced without --overwrite
    assert again.returncode == 0, again.stderr
    foreign = tmp_path / "mine.glb"
    foreign.write_bytes(b"a user's file")
    refused = optimize(src, "-o", foreign)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1 and "mine.glb" in refused.stderr
    assert foreign.read_bytes() == b"a user's file"
    onto_input = optimize(src, "-o", src, "--overwrite")
    assert onto_input.returncode == 2 and "input" in onto_input.stderr
    assert glb_record(src)[0]["command"] == "export.glb"  # the input is untouched


@pytest.mark.slow
def test_bad_option_names_its_flag(tmp_path):
    src = write_plain(tmp_path)
    proc = optimize(src, "-o", tmp_path / "o.glb", "--lod", "0.25,0.5")
    assert proc.returncode == 2 and "--lod" in proc.stderr and proc.stderr.count("\n") == 1
    proc = optimize(src, "-o", tmp_path / "o.glb", "--quality", "0")
    assert proc.returncode == 2 and "--quality" in proc.stderr


def test_export_web_stamps_its_own_command(tmp_path):
    path, stats = write_web(tmp_path, "w.glb", textures="keep")
    rec, intact = glb_record(path)
    assert rec["command"] == "export.web" and intact
    assert stats["bytes_after"] > 0 and stats["geometry"]["triangles"] > 0
