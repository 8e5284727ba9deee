"""Chart unwrap benchmark: texprep's ``atlas`` method against raw xatlas defaults, one run.

Run: .venv/bin/python benchmarks/bench_atlas.py [--data DIR] [--big FILE] [--skip-xatlas-over N]
     [--only NAME] [--repeat N]
     .venv/bin/python benchmarks/bench_atlas.py --baseline OLD_CHECKOUT [--only NAME] [--repeat N] [--calls N]

For spot, max-planck, stanford-bunny, igea and a 1M-triangle bunny (``--big``, e.g. the file
``benchmarks/bench_io.py --keep DIR`` writes) it prints faces, raw xatlas seconds, atlas
seconds, their ratio, L2, L-infinity, charts, seam length, packing efficiency and peak memory.
Both methods are measured the same way (texprep.metrics.distortion on the packed atlas, mesh
centred and scaled to 64 units so xatlas's absolute epsilons fit). Each run is a fresh child
process; peak memory is its VmHWM. Raw xatlas is skipped above ``--skip-xatlas-over`` faces
(default 300k: measured 200-350 s on the 268k igea, and its time grows faster than linearly, so
the 1.1M mesh would pass 10 minutes; not measured).

``--baseline DIR`` instead times this tree's atlas unwrap (``uv_space="tiles"``, as the bake
calls it) against the texprep of another checkout DIR (e.g. ``git worktree add /tmp/old HEAD``
before a change), in the same run: fresh children alternate old and new ``--repeat`` times,
each timing ``--calls`` calls after one warm-up call (imports and first-touch pages are not
timed). It prints the best and median wall and CPU seconds per call, new / old, and whether
the two trees give the same bytes (UVs, indices, vmapping, chart ids).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np
from timing import status_mb

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _child(path: str, method: str, queue) -> None:
    from texprep.geometry.io import load_mesh
    from texprep.metrics.distortion import measure
    from texprep.types import Mesh

    m = load_mesh(path)
    lo, hi = m.positions.min(0), m.positions.max(0)
    pos = (m.positions - 0.5 * (lo + hi)) * (64.0 / float((hi - lo).max()))
    mesh = Mesh(pos, m.indices, name=m.name)
    t0 = time.perf_counter()
    if method == "xatlas":
        import xatlas

        atlas = xatlas.Atlas()
        atlas.add_mesh(pos.astype(np.float32), m.indices.astype(np.uint32))
        atlas.generate()
        vm, idx, uv = atlas.get_mesh(0)
        seconds = time.perf_counter() - t0
        uv = uv.astype(np.float64) * (atlas.width, atlas.height) / max(atlas.width, atlas.height)
        charts = atlas.chart_count
        vm, idx = vm.astype(np.int64), idx.astype(np.int64)
    else:
        from texprep.geometry.atlas import AtlasOptions, atlas_layout

        lay = atlas_layout(mesh, uv_space="atlas", options=AtlasOptions(padding=0), isolate=False)
        seconds = time.perf_counter() - t0
        vm, idx, uv, charts = lay.vmapping, lay.indices, lay.uv, lay.stats["n_charts"]
    r = measure(pos[vm], idx, uv)  # welded by position for both: source UV seams do not count
    queue.put({
        "seconds": seconds, "l2": r["l2_stretch"], "linf": r["linf_stretch"], "charts": charts,
        "seam": r["seam_length"], "packing": r["packing_efficiency"], "flips": r["flipped_faces"],
        "peak_mb": status_mb("VmHWM"), "faces": m.n_faces,
    })  # fmt: skip


def _tree_child(root: str, path: str, calls: int, queue) -> None:
    """Time ``calls`` atlas unwraps by the texprep of checkout ``root`` ('' = this tree)."""
    import hashlib

    if root:  # the editable install's finder would win over sys.path: drop it
        sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
        sys.path.insert(0, root)
    import texprep

    want = Path(root or REPO).resolve()
    if want not in Path(texprep.__file__).resolve().parents:
        raise SystemExit(f"imported {texprep.__file__}, not the tree {want}")
    from texprep.cli import small_pages
    from texprep.geometry.atlas import atlas_layout
    from texprep.geometry.io import load_mesh

    small_pages()  # numpy's page advice as the command line sets it
    mesh = load_mesh(path)
    lay = atlas_layout(mesh)
    digest = hashlib.sha256(b"".join(a.tobytes() for a in (lay.uv, lay.indices, lay.vmapping, lay.chart_ids)))
    wall, cpu = [], []
    for _ in range(calls):
        t0, c0 = time.perf_counter(), time.process_time()
        atlas_layout(mesh)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    queue.put({"wall": wall, "cpu": cpu, "digest": digest.hexdigest(), "faces": mesh.n_faces})


def _child_result(target, args, timeout: float) -> dict | None:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=target, args=(*args, q))
    p.start()
    p.join(timeout)
    if p.is_alive():
        p.kill()
        p.join()
        return None
    return q.get() if not q.empty() else None


def baseline(files: list[Path], old_root: str, repeat: int, calls: int, timeout: float) -> None:
    """This tree's atlas unwrap against checkout ``old_root``'s, alternating fresh children."""
    print(f"{'mesh':<24}{'faces':>8}  {'old wall best/med':>18} {'new wall best/med':>18} {'new/old':>8}"
          f"  {'old CPU best/med':>17} {'new CPU best/med':>17} {'new/old':>8}  same bytes")
    for f in files:
        runs: dict[str, dict] = {"old": {"wall": [], "cpu": []}, "new": {"wall": [], "cpu": []}}
        digests, faces = {}, 0
        for i in range(repeat):
            for name in ("old", "new") if i % 2 == 0 else ("new", "old"):  # alternate: drift hits both
                r = _child_result(_tree_child, (old_root if name == "old" else "", str(f), calls), timeout)
                if r is None:
                    raise SystemExit(f"{f.name}: the {name} tree's run failed or timed out")
                runs[name]["wall"] += r["wall"]
                runs[name]["cpu"] += r["cpu"]
                digests[name], faces = r["digest"], r["faces"]

        def fig(name, key, runs=runs):
            v = sorted(runs[name][key])
            return min(v), v[len(v) // 2]

        (ow, owm), (nw, nwm), (oc, ocm), (nc, ncm) = fig("old", "wall"), fig("new", "wall"), fig("old", "cpu"), fig("new", "cpu")
        print(f"{f.stem:<24}{faces:>8}  {ow:8.3f}/{owm:<9.3f} {nw:8.3f}/{nwm:<9.3f} {nw / ow:5.2f}/{nwm / owm:<4.2f}"
              f"  {oc:8.3f}/{ocm:<8.3f} {nc:8.3f}/{ncm:<8.3f} {nc / oc:5.2f}/{ncm / ocm:<4.2f}  "
              f"{'yes' if digests['old'] == digests['new'] else 'NO'}", flush=True)


def run(path: str, method: str, timeout: float) -> dict | None:
    return _child_result(_child, (path, method), timeout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("TEXPREP_DATA"), required=not os.environ.get("TEXPREP_DATA"),
                    help="the test data folder (default: $TEXPREP_DATA)")
    ap.add_argument("--big", help="a 1M-triangle mesh (bench_io.py --keep DIR writes bunny-1m.ply)")
    ap.add_argument("--skip-xatlas-over", type=int, default=300_000)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--only", help="only the meshes whose file name contains this")
    ap.add_argument("--repeat", type=int, default=1, help="best seconds of N runs each (xatlas and atlas alternate)")
    ap.add_argument("--baseline", metavar="DIR", help="time against the texprep of this checkout instead of xatlas")
    ap.add_argument("--calls", type=int, default=5, help="--baseline: timed calls per child (after one warm-up)")
    args = ap.parse_args()
    models = Path(args.data) / "models"
    files = [models / "spot" / "spot_triangulated.obj", models / "max-planck.obj",
             models / "stanford-bunny.obj", models / "igea.ply"]
    if args.big:
        files.append(Path(args.big))
    if args.only:
        files = [f for f in files if args.only in f.name]
    print(f"load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores")
    if args.baseline:
        baseline(files, str(Path(args.baseline).resolve()), max(args.repeat, 2), args.calls, args.timeout)
        print(f"load average at end {os.getloadavg()[0]:.2f}")
        return
    head = f"{'mesh':<24}{'faces':>9} {'xatlas s':>9} {'atlas s':>8} {'ratio':>6}  {'L2 x/a':>15} {'Linf x/a':>13} {'charts x/a':>11} {'seam x/a':>15} {'pack x/a':>11} {'MB x/a':>11}"
    print(head)
    for f in files:
        from texprep.geometry.io import load_mesh

        n = load_mesh(f).n_faces
        a = x = None
        for _ in range(args.repeat):  # alternate, so load drifts hit both alike
            ra = run(str(f), "atlas", args.timeout)
            rx = run(str(f), "xatlas", args.timeout) if n <= args.skip_xatlas_over else None
            a = ra if a is None or (ra and ra["seconds"] < a["seconds"]) else a
            x = rx if x is None or (rx and rx["seconds"] < x["seconds"]) else x
        skipped = "skip" if n > args.skip_xatlas_over else "t/o"

        def pair(key, fmt, x=x, a=a, skipped=skipped):
            xs = format(x[key], fmt) if x else skipped
            return f"{xs}/{format(a[key], fmt)}" if a else f"{xs}/-"

        ratio = f"{x['seconds'] / a['seconds']:.1f}x" if x and a else "-"
        print(f"{f.stem:<24}{n:>9} {x['seconds'] if x else float('nan'):>9.2f} {a['seconds'] if a else float('nan'):>8.2f} {ratio:>6}  "
              f"{pair('l2', '.4f'):>15} {pair('linf', '.3f'):>13} {pair('charts', 'd'):>11} {pair('seam', '.1f'):>15} "
              f"{pair('packing', '.3f'):>11} {pair('peak_mb', '.0f'):>11}", flush=True)
        if x and a:
            print(f"{'':<24}checks: L2 {a['l2'] / x['l2'] - 1:+.2%} (<= +0.5%), Linf {a['linf'] / x['linf']:.2f}x (<= 1.1), "
                  f"charts {a['charts'] / x['charts']:.2f}x, seam {a['seam'] / x['seam']:.2f}x (<= 1.5), "
                  f"packing {a['packing'] - x['packing']:+.3f} (>= -0.05), flips {a['flips']}")


if __name__ == "__main__":
    main()
