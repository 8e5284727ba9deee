"""Child processes are bounded: a default timeout, and none outlives a killed parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from texprep.errors import InputError, NativeCrash
from texprep.isolate import child_timeout, run_isolated

PARENT = (
    "import time\n"
    "from texprep.isolate import run_isolated\n"
    "run_isolated(time.sleep, 120, label='long sleep')\n"
)


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a live process, None if it is gone or a zombie."""
    try:
        raw = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = raw[raw.rindex(")") + 2 :].split()
    return None if fields[0] in "ZX" else (fields[0], int(fields[1]))


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None and st[1] == pid:
                out.append(int(entry))
    return out


def _wait(cond, seconds: float) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return cond()


def _child_dirs(parent: int) -> list[Path]:
    return list(Path(tempfile.gettempdir()).glob(f"texprep-child-{parent}-*"))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux-only")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_children_die_with_a_killed_parent_and_clean_up(sig):
    parent = subprocess.Popen([sys.executable, "-c", PARENT])
    try:
        # the guard is the parent's child; the worker running time.sleep is the guard's child
        assert _wait(lambda: bool(_children(parent.pid)) and bool(_children(_children(parent.pid)[0])), 60)
        guard = _children(parent.pid)[0]
        worker = _children(guard)[0]
        dirs = _child_dirs(parent.pid)
        assert len(dirs) == 1 and dirs[0].is_dir()
        os.kill(parent.pid, sig)
        parent.wait(timeout=30)
        assert _wait(lambda: _stat(guard) is None and _stat(worker) is None, 5.0), (guard, worker)
        assert _wait(lambda: not dirs[0].exists(), 5.0)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait(timeout=30)


@pytest.mark.slow
def test_default_timeout_applies_and_is_settable(monkeypatch):
    monkeypatch.setenv("TEXPREP_CHILD_TIMEOUT", "1.5")
    assert child_timeout() == 1.5
    start = time.monotonic()
    with pytest.raises(NativeCrash, match=r"^sleep: timed out after 1.5 s$"):
        run_isolated(time.sleep, 60.0, label="sleep")  # no timeout= given: the default
    assert time.monotonic() - start < 15.0
    monkeypatch.setenv("TEXPREP_CHILD_TIMEOUT", "soon")
    with pytest.raises(InputError, match="TEXPREP_CHILD_TIMEOUT"):
        child_timeout()
    monkeypatch.delenv("TEXPREP_CHILD_TIMEOUT")
    assert child_timeout() == 1800.0


def test_child_has_a_private_temp_folder_removed_after_it_ends():
    inside = run_isolated(tempfile.gettempdir, label="tmp")
    assert Path(inside).name.startswith(f"texprep-child-{os.getpid()}-")
    assert not Path(inside).exists()


def test_folders_of_dead_children_are_swept():
    import fcntl

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, timeout=60)
    dead = int(gone.stdout)
    stale = Path(tempfile.mkdtemp(prefix=f"texprep-child-{dead}-"))
    (stale / ".lock").write_bytes(b"")  # nobody holds its lock: everyone using it is gone
    (stale / "left.bin").write_bytes(b"x")
    busy = Path(tempfile.mkdtemp(prefix=f"texprep-child-{dead}-"))  # e.g. another PID namespace
    fd = os.open(busy / ".lock", os.O_CREAT | os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        assert run_isolated(int, "5", label="int") == 5
        assert not stale.exists()
        assert busy.exists()  # its lock is held: left alone whatever its name says
    finally:
        os.close(fd)
        (busy / ".lock").unlink()
        busy.rmdir()
