"""`texprep render --turntable N`: its range is checked before anything is built, and its frames
are one output, whole or not at all."""

from __future__ import annotations

import subprocess
import sys

import pytest
from test_safety_env import fill, tiny  # noqa: F401 - tiny: the 1 MiB tmpfs fixture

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


# --- whole or not at all, and texprep's proof on every frame (issue 22, B17) -------------------

def _tri(tmp_path):
    model = tmp_path / "tri.obj"
    model.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    return model


def test_a_failure_while_the_frames_are_written_leaves_none_of_them(tmp_path):
    from texprep.atomic import atomic_files

    targets = [tmp_path / f"spin_{i:03d}.png" for i in range(6)]
    targets[2].write_bytes(b"an earlier frame")
    with pytest.raises(InputError, match="spin_000.png: cannot write: no space left"), atomic_files(targets) as tmps:
        for i, tmp in enumerate(tmps):
            if i == 4:
                raise OSError(28, "No space left on device")  # as a full disk does mid-turntable
            tmp.write_bytes(b"new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spin_002.png"]  # no frame, no staging left
    assert targets[2].read_bytes() == b"an earlier frame"


def test_frames_carry_texprep_proof_so_a_rerun_replaces_them_and_an_edit_stops_it(tmp_path):
    from PIL import Image

    from texprep.image_record import image_record

    out, model = tmp_path / "spin.png", _tri(tmp_path)
    opts = RenderOptions(mode="normals", size=24)
    first = render_file(model, out, opts, turntable=3)["outputs"]
    assert [p.rsplit("/", 1)[1] for p in first] == ["spin_000.png", "spin_001.png", "spin_002.png", "spin.webp"]
    for p in first:
        rec, intact = image_record(p)
        assert intact and rec["command"] == "render"
    assert Image.open(tmp_path / "spin.webp").n_frames == 3 and Image.open(first[0]).size == (24, 24)
    assert render_file(model, out, opts, turntable=3)["outputs"] == first  # its own frames: no --overwrite needed
    edited = tmp_path / "spin_001.png"
    edited.write_bytes(edited.read_bytes() + b"x")
    assert image_record(edited)[1] is False
    with pytest.raises(InputError, match="changed since texprep wrote it"):
        render_file(model, out, opts, turntable=3)
    (tmp_path / "spin_002.png").write_bytes(b"a user's file")
    assert image_record(tmp_path / "spin_002.png") is None


@pytest.mark.slow
def test_a_turntable_that_fills_the_disk_leaves_no_frame_and_the_retry_runs(tiny):  # noqa: F811

    model = _tri(tiny.parent)
    fill(tiny, 40_000)  # room for a few frames, not twelve and the animation
    res = _render(model, "--mode", "normals", "--size", 128, "--turntable", 12, "-o", tiny / "spin.png")
    assert res.returncode == 2 and "no space left" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tiny.iterdir()) == ["ballast"]  # not frames 000-004
    (tiny / "ballast").unlink()
    res = _render(model, "--mode", "normals", "--size", 128, "--turntable", 12, "-o", tiny / "spin.png")
    assert res.returncode == 0, res.stderr
    assert len(list(tiny.glob("spin_*.png"))) == 12 and (tiny / "spin.webp").is_file()
