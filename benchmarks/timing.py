"""Shared by the benchmark scripts: best-of-N wall time, a machine yardstick, peak memory."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path


def data_root() -> Path:
    """The test data folder: TEXPREP_DATA only (the repository never guesses where it lies)."""
    if not os.environ.get("TEXPREP_DATA"):
        sys.exit("set TEXPREP_DATA to the test data folder (the one with SOURCES.md)")
    return Path(os.environ["TEXPREP_DATA"])


def best_of(fn: Callable[[], object], repeat: int) -> float:
    """The fastest of ``repeat`` calls, in seconds (the least disturbed by other load)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


@functools.cache  # compile once per run of a benchmark
def installed_like_env(root) -> dict[str, str]:
    """The environment of a command run as an installed texprep runs: bytecode compiled (pip
    compiles a wheel's modules at install), so no run pays for compiling source; a
    PYTHONDONTWRITEBYTECODE inherited from a sandbox would make every run compile again."""
    import compileall
    import os
    import sysconfig

    compileall.compile_dir(str(root), quiet=2, workers=0)
    compileall.compile_dir(sysconfig.get_paths()["purelib"], quiet=2, workers=0)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return dict(env)


def machine_reference(repeat: int = 5) -> float:
    """Best wall time of a fresh ``python -c "import numpy"``: a yardstick printed beside absolute
    targets, since this VM's speed drifts by up to 1.8x over a day (0.090 s on a fast hour)."""
    import subprocess
    import sys

    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import numpy"], check=True)
        best = min(best, time.perf_counter() - t0)
    return best


def status_mb(key: str) -> float:
    """This process's /proc/self/status entry in MiB: VmRSS now, VmHWM its own peak. Not
    ru_maxrss: Linux carries the spawning process's peak across exec into it."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
    raise KeyError(key)


def reset_peak() -> float:
    """Reset this process's peak-RSS counter (VmHWM) and return its RSS now, in MiB: the base a
    step's VmHWM is read against, so what the setup held at its own peak does not count."""
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")
    return status_mb("VmRSS")


# forks (a fresh small process, so the exec'd command's ru_maxrss is its own, not the benchmark's
# peak, which exec would carry over), runs argv[2:] and writes {"s", "mb", "rc"} to argv[1]
_PEAK = r"""
import json, os, sys, time
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    try:
        os.execvp(sys.argv[2], sys.argv[2:])
    finally:
        os._exit(127)
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as fh:
    json.dump({"s": time.perf_counter() - t0, "mb": usage.ru_maxrss / 1024,
               "rc": os.waitstatus_to_exitcode(status)}, fh)
"""


def run_with_peak(cmd: list[str], **kw) -> tuple[float, float, subprocess.CompletedProcess]:
    """(wall s, peak RSS MiB, the finished process) of ``cmd``, its peak its own (_PEAK)."""
    import json
    import os
    import sys
    import tempfile

    fd, path = tempfile.mkstemp(suffix=".json")
    os.close(fd)
    try:
        proc = subprocess.run([sys.executable, "-c", _PEAK, path, *cmd], **kw)
        with open(path) as fh:
            got = json.load(fh)
    finally:
        os.unlink(path)
    proc.returncode = got["rc"]
    return got["s"], got["mb"], proc
