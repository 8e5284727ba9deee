"""Pre-flight probes: a sweep removes a killed run's empty probe, never a live run's."""

from __future__ import annotations

import os
import subprocess
import sys

from texprep.atomic import PROBE, _staging_entries
from texprep.ownership import preflight


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid  # reaped: no process has it (pids are not reused this fast)


def test_a_sweep_keeps_a_live_runs_probe_and_removes_dead_and_old_ones(tmp_path):
    live = tmp_path / f"{PROBE}{os.getpid()}-aaaa"
    dead = tmp_path / f"{PROBE}{_dead_pid()}-bbbb"
    old = tmp_path / f"{PROBE}cccc"  # before probes carried a pid
    for p in (live, dead, old):
        p.mkdir()
    _staging_entries(tmp_path)
    assert live.is_dir() and not dead.exists() and not old.exists()


def test_preflight_leaves_no_probe_and_survives_a_sweep_racing_it(tmp_path):
    preflight(tmp_path / "out.glb", folder=False)
    assert not any(p.name.startswith(PROBE) for p in tmp_path.iterdir())
    # many pre-flights and sweeps at once in other processes: none fails, none is left
    code = ("import sys; from pathlib import Path; from texprep.ownership import preflight; "
            "from texprep.atomic import _staging_entries\n"
            "for i in range(200):\n preflight(Path(sys.argv[1]) / 'x.glb', folder=False); _staging_entries(Path(sys.argv[1]))")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path)]) for _ in range(3)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0, 0]
    assert not any(p.name.startswith(PROBE) for p in tmp_path.iterdir())
