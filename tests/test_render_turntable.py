"""`texprep render --turntable N`: its range is checked before anything is built, and its frames
are one output, whole or not at all."""

from __future__ import annotations

import subprocess
import sys

import pytest

from texprep.errors import InputError
from texprep.render.job import MAX_TURNTABLE, render_file
from texprep.render.scene import RenderOptions


def _render(*args):
    return subprocess.run([sys.executable, "-m", "texprep", "render", *map(str, args)], capture_output=True, text=True)


@pytest.mark.parametrize("n", [MAX_TURNTABLE + 1, 100000, 10**8, -1, True, 2.5])
def test_a_turntable_out_of_range_is_refused_before_any_work(tmp_path, n):
    # issue 22 B10: the check ran after a per-frame pre-flight of every one of N outputs; the
    # model here does not exist, so a refusal naming the turntable proves nothing was built first
    with pytest.raises(InputError, match="turntable must be a whole number of frames"):
        render_file(tmp_path / "missing.obj", tmp_path / "spin.png", RenderOptions(size=8), turntable=n)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_the_command_refuses_a_huge_turntable_in_one_line(data_dir, tmp_path):
    res = _render(data_dir / "models" / "suzanne.obj", "--turntable", 100000, "-o", tmp_path / "spin.png")
    assert res.returncode == 2 and "--turntable" in res.stderr and "720" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == []
