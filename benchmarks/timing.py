"""Shared by the benchmark scripts: best-of-N wall time."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable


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
