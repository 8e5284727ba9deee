"""SIGTERM ends a texprep command as ^C does (exit 130, temp files removed); what SIGKILL leaves is swept.

Every command runs with TMPDIR set to a folder of the test's own, so "nothing left behind" is
checked on that folder alone, never on the shared /tmp.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from texprep.process import LOCK, PROC_PREFIX, sweep_stale

TIMEOUT = 300


def _env(tmp_root: Path) -> dict[str, str]:
    return {**os.environ, "TMPDIR": str(tmp_root)}


def _texprep(args: list[str], tmp_root: Path, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "texprep", *args], env=_env(tmp_root), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, **kwargs)


def _wait_for(cond, proc: subprocess.Popen, limit: float = 120) -> None:
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        if cond():
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("the command never got there")


def _child_running(tmp_root: Path) -> bool:
    """An isolated child (xatlas) has started: its folder is inside the process's own temp folder."""
    return any(tmp_root.glob(f"{PROC_PREFIX}*/texprep-child-*"))


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


@pytest.mark.slow
def test_sigterm_during_an_xatlas_unwrap_exits_130_and_leaves_no_temp_folder(data_dir, tmp_path):
    tmp_root = tmp_path / "tmp"
    tmp_root.mkdir()
    out = tmp_path / "bunny.glb"
    proc = _texprep(["unwrap", str(data_dir / "models/stanford-bunny.obj"), "--method", "xatlas",
                     "--pack", str(data_dir / "textures/metal_plate"), "-o", str(out)], tmp_root)
    _wait_for(lambda: _child_running(tmp_root), proc)
    os.kill(proc.pid, signal.SIGTERM)  # what `kill`, systemd and `timeout` send
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert _lines(err) == ["interrupted"], err
    assert not out.exists()
    assert list(tmp_root.iterdir()) == []  # the pack's ingest folder, the child's folder: all gone


@pytest.mark.slow
def test_sigterm_of_a_batch_exits_130_with_run_json_interrupted(data_dir, tmp_path):
    tmp_root = tmp_path / "tmp"
    tmp_root.mkdir()
    recipe = tmp_path / "r.toml"
    recipe.write_text(
        f'template = "{{model}}.glb"\n[inputs]\nmodel = ["{data_dir}/models/stanford-bunny.obj", '
        f'"{data_dir}/models/igea.ply"]\n[[stage]]\nuse = "load"\n[[stage]]\nuse = "uv.xatlas"\n'
        '[[stage]]\nuse = "export.glb"\n'
    )
    out = tmp_path / "out"
    proc = _texprep(["run", str(recipe), "-o", str(out), "--workers", "1"], tmp_root)
    _wait_for(lambda: _child_running(tmp_root) and (out / "run.json").exists(), proc)
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert len(_lines(err)) == 1 and "interrupted" in err and "run again to resume" in err, err
    assert json.loads((out / "run.json").read_text())["run"]["state"] == "interrupted"
    assert list(tmp_root.iterdir()) == []


KEEP_TEMP = """
import sys, tempfile, time
from texprep.process import private_tempdir
private_tempdir()
render = tempfile.mkdtemp(prefix="texprep-render-")  # as the render stage makes its work folder
open(render + "/frame.png", "wb").write(b"half a frame")
print(render, flush=True)
time.sleep(120)
"""


@pytest.mark.slow
def test_what_a_killed_process_left_is_swept_by_the_next_start_and_a_live_ones_is_kept(tmp_path):
    tmp_root = tmp_path / "tmp"
    tmp_root.mkdir()
    start = [sys.executable, "-c", KEEP_TEMP]
    killed = subprocess.Popen(start, env=_env(tmp_root), stdout=subprocess.PIPE, text=True)
    alive = subprocess.Popen(start, env=_env(tmp_root), stdout=subprocess.PIPE, text=True)
    try:
        dead_render = Path(killed.stdout.readline().strip())
        live_render = Path(alive.stdout.readline().strip())
        assert dead_render.parent.name.startswith(f"{PROC_PREFIX}{killed.pid}-")  # marked with its pid
        killed.kill()  # SIGKILL: no handler, no atexit
        killed.wait(30)
        assert dead_render.exists()
        other = tmp_root / "texprep-render-not-ours"  # no lock file: not provably texprep's, kept
        other.mkdir()
        done = subprocess.run([sys.executable, "-m", "texprep", "--help"], env=_env(tmp_root),
                              capture_output=True, timeout=TIMEOUT)
        assert done.returncode == 0
        assert not dead_render.parent.exists()
        assert live_render.exists() and other.exists()
        assert sorted(p.name for p in tmp_root.iterdir()) == sorted([live_render.parent.name, other.name])
    finally:
        for proc in (killed, alive):
            proc.kill()
            proc.wait(30)


def test_sweep_removes_only_unlocked_folders_with_the_lock_file(tmp_path):
    stale = tmp_path / f"{PROC_PREFIX}1-abc"
    stale.mkdir()
    (stale / LOCK).touch()
    (stale / "texprep-render-x").mkdir()
    unmarked = tmp_path / f"{PROC_PREFIX}2-abc"  # being set up: no lock file yet
    unmarked.mkdir()
    link = tmp_path / f"{PROC_PREFIX}3-abc"
    link.mkdir()
    (link / LOCK).symlink_to(tmp_path / "elsewhere")
    assert sweep_stale(str(tmp_path)) == [str(stale)]
    assert unmarked.exists() and link.exists() and not stale.exists()
