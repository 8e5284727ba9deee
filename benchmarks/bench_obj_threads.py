"""Benchmark: the chunked OBJ reader with two threads against itself with one (the peer).

The file (default: the 1.1M-triangle bunny that benchmarks/bench_io.py builds, ``--keep DIR``
there) is read with ``obj.stream.read_regular(path, threads=t)`` for t = 1 and 2, alternating,
best of ``--repeat`` each, with the command's small_pages; the arrays are compared bit for bit.
Besides wall time it prints CPU time over wall time: 2.0 would be both cores busy all along,
1.0 no overlap. The cores are shared with other work: only same-run ratios mean anything, and
a busy second core leaves nothing to overlap with (the load average is printed).

    .venv/bin/python benchmarks/bench_obj_threads.py [PATH] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from texprep.cli import small_pages
from texprep.geometry.obj import stream as obj_stream

FIELDS = ("positions", "faces", "uvs", "normals", "face_line", "face_material", "face_group")


def timed(path: Path, threads: int) -> tuple[float, float, object]:
    wall, cpu = time.perf_counter(), time.process_time()
    mesh = obj_stream.read_regular(path, threads=threads)
    return time.perf_counter() - wall, time.process_time() - cpu, mesh


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("path", nargs="?", default="/tmp/h12/big/bunny-1m.obj")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    small_pages()  # as every command: no transparent huge pages for numpy
    path = Path(args.path)
    print(f"load average {os.getloadavg()[0]:.2f} (2 cores, shared); {path.name}, "
          f"{path.stat().st_size / 1e6:.0f} MB; default threads {obj_stream.THREADS}")
    one, two = timed(path, 1)[2], timed(path, 2)[2]
    assert one is not None, "not a regular file: the general path reads it, in one thread"
    for name in FIELDS:  # the same arrays, bit for bit
        a, b = getattr(one, name), getattr(two, name)
        assert (a is None and b is None) or (a.dtype == b.dtype and a.tobytes() == b.tobytes()), name
    del one, two
    best = {1: (float("inf"), 0.0), 2: (float("inf"), 0.0)}
    for _ in range(args.repeat):
        for threads in (1, 2):  # alternating: both see the same load
            wall, cpu, mesh = timed(path, threads)
            del mesh
            best[threads] = min(best[threads], (wall, cpu))
    for threads, (wall, cpu) in best.items():
        print(f"threads {threads}: best {wall:.3f} s, CPU {cpu:.3f} s ({cpu / wall:.2f} cores)")
    print(f"ratio 1 thread / 2 threads: {best[1][0] / best[2][0]:.2f}x; "
          f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
