"""Metrics benchmark: `measure` on a 1M-triangle UV sphere, vs pymeshlab's distortion filter.

Run: python benchmarks/bench_metrics.py [--faces 1000000] [--repeat 3] [--stages]
Every measurement runs in a fresh child process. Ours reports wall time (best of --repeat),
the tracemalloc peak (numpy registers its buffers with tracemalloc) and the peak-RSS growth;
pymeshlab allocates natively, so only its RSS growth is meaningful. Target: <= 1 s, <= 1 GB.
--stages also times the pieces of `measure` (best of --repeat each, same child process).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from timing import best_of, reset_peak, status_mb

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def uv_sphere(n_faces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Equirectangular unit sphere with about n_faces triangles (a seam and two pole fans)."""
    rows = max(2, int(round(np.sqrt(n_faces / 4))))
    cols = 2 * rows
    theta = np.linspace(0.0, np.pi, rows + 1)
    phi = np.linspace(0.0, 2 * np.pi, cols + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    pos = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
    pos[:, -1] = pos[:, 0]  # bit-equal seam copies, so the seam welds
    pos[0], pos[-1] = pos[0, 0], pos[-1, 0]
    pos = pos.reshape(-1, 3)
    uv = np.stack([p / (2 * np.pi), 1.0 - t / np.pi], -1).reshape(-1, 2)
    ij = np.arange((rows + 1) * (cols + 1)).reshape(rows + 1, cols + 1)
    a, b = ij[:-1, :-1].ravel(), ij[:-1, 1:].ravel()
    c, d = ij[1:, 1:].ravel(), ij[1:, :-1].ravel()
    idx = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])
    return pos, idx, uv


def _stages(n_faces: int, repeat: int, queue) -> None:
    from texprep.metrics import charts
    from texprep.metrics.distortion import _analyse, _summary

    pos, idx, uv = uv_sphere(n_faces)
    pid = charts.weld_positions(pos)
    an = _analyse(pos, idx, uv, 1.0, pid, per_face=False)
    rows = [
        ("weld_positions", best_of(lambda: charts.weld_positions(pos), repeat)),
        ("uv_topology", best_of(lambda: charts.uv_topology(idx, pid, uv), repeat)),
        (
            "_analyse (incl. uv_topology)",
            best_of(lambda: _analyse(pos, idx, uv, 1.0, pid, False), repeat),
        ),
        ("_summary (percentiles, sums)", best_of(lambda: _summary(an), repeat)),
    ]
    queue.put(rows)


def _ours(n_faces: int, repeat: int, queue) -> None:
    from texprep.metrics.distortion import measure

    pos, idx, uv = uv_sphere(n_faces)
    measure(*uv_sphere(2000))  # import and warm up outside the timing
    base = reset_peak()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        measure(pos, idx, uv)
        times.append(time.perf_counter() - t0)
    tracemalloc.start()
    out = measure(pos, idx, uv)
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    queue.put((len(idx), min(times), peak, status_mb("VmHWM") - base, out["angle"]["mean"]))


def _pymeshlab(n_faces: int, repeat: int, queue) -> None:
    import pymeshlab

    pos, idx, uv = uv_sphere(n_faces)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(pos, idx.astype(np.int32), v_tex_coords_matrix=uv))
    base = reset_peak()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        ms.compute_scalar_by_aspect_ratio_per_face(metric="Texture Angle Distortion")
        ms.compute_scalar_by_aspect_ratio_per_face(metric="Texture Area Distortion")
        q = ms.current_mesh().face_scalar_array()
        times.append(time.perf_counter() - t0)
    queue.put((len(idx), min(times), float("nan"), status_mb("VmHWM") - base, float(np.mean(q))))


def _run(target, n_faces: int, repeat: int):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=target, args=(n_faces, repeat, queue))
    proc.start()
    try:
        return queue.get(timeout=600)
    finally:
        proc.join(timeout=5)
        if proc.exitcode not in (0, None):
            print(f"{target.__name__} child exited with {proc.exitcode}", file=sys.stderr)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--faces", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--stages", action="store_true", help="also time the pieces of measure")
    args = ap.parse_args()
    ours = _run(_ours, args.faces, args.repeat)
    peer = _run(_pymeshlab, args.faces, args.repeat)
    print(f"{'what':44s} {'faces':>9s} {'time s':>8s} {'tracemalloc MB':>15s} {'RSS+ MB':>8s}")
    print(
        f"{'texprep measure (all metrics, charts, seams)':44s} {ours[0]:9d} {ours[1]:8.3f} "
        f"{ours[2]:15.0f} {ours[3]:8.0f}"
    )
    print(
        f"{'pymeshlab angle + area distortion filters':44s} {peer[0]:9d} {peer[1]:8.3f} "
        f"{'n/a':>15s} {peer[3]:8.0f}"
    )
    print(f"time ratio texprep / pymeshlab: {ours[1] / peer[1]:.2f}")
    ok = ours[1] <= 1.0 and ours[2] <= 1024
    print(f"target (<= 1 s, <= 1 GB): {'met' if ok else 'MISSED'}")
    if args.stages:
        for name, t in _run(_stages, args.faces, args.repeat):
            print(f"  {name:42s} {t:8.3f} s")


if __name__ == "__main__":
    main()
