"""Batch benchmark: 4 shared models x 3 projections x 2 packs (24 cells, no xatlas).

Run: python benchmarks/bench_run.py [--data DIR] [--workers 2] [--repeat 2] [--no-dask]
In one run it times, in --repeat interleaved rounds, each into a fresh output and cache folder:
  loop   a plain Python loop over the stage calls (no runner: no hashes, no run.json)
  runner run_batch with workers=1 (the same work plus hashing, records, run.json)
  pool   run_batch with the local process pool of --workers workers
  resume run_batch again on the pool's folder with nothing left to do, in a fresh process
  dask   run_batch on a distributed.LocalCluster of --workers worker processes
and prints pool/loop speed-up (target >= 1.7x on 2 cores), the runner's overhead per cell
(target <= 50 ms), the resumed run (target <= 1 s) and dask/pool. Outputs of every run are
checked to be byte-identical to the loop's.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from texprep import registry  # noqa: E402
from texprep.batch import Cell, RecipePlan, run_batch  # noqa: E402
from texprep.context import RunContext  # noqa: E402

# 5.9k to 269k triangles: the cells range from tens of milliseconds to about two seconds
MODELS = ("spot/spot_triangulated.obj", "max-planck.obj", "stanford-bunny.obj", "igea.ply")
METHODS = ("spherical", "cylindrical", "box")
PACKS = ("metal_plate_02", "wood_cabinet_worn_long")


def build_plan(data: Path, out: Path, cache: Path) -> RecipePlan:
    ctx = RunContext(out_dir=out, name_template="{model}__{method}__{pack}.glb", cache_dir=cache)
    cells = []
    for m in MODELS:
        model = data / "models" / m
        for method in METHODS:
            for p in PACKS:
                pack = data / "textures" / p
                values = {"model": model.stem, "method": method, "pack": p}
                stages = (
                    registry.make("load", path=model), registry.make("material.ingest", pack=pack),
                    registry.make(f"uv.{method}"), registry.make("tangents"), registry.make("export.glb"),
                )
                cctx = ctx.with_values(**values)
                outputs = tuple(o for s in stages for o in s.outputs(cctx))
                cells.append(Cell("__".join(values.values()), values, {"model": model, "pack": pack}, stages, outputs))
    return RecipePlan("bench_run", None, out, tuple(cells), ctx)


def plain_loop(plan: RecipePlan) -> None:
    """The same library calls with no runner around them."""
    for cell in plan.cells:
        ctx = plan.ctx.with_values(**cell.values)
        asset = None
        for stage in cell.stages:
            asset = stage(asset, ctx)


def outputs(plan: RecipePlan) -> dict[str, bytes]:
    return {os.path.relpath(p, plan.out_dir): Path(p).read_bytes() for c in plan.cells for p in c.outputs}


BUSY: dict[str, list[float]] = {}  # per variant: how busy all cores were while it ran (0..1)


def _cpu_ticks() -> tuple[int, int] | None:
    """(busy, total) jiffies of all cores since boot, from /proc/stat (None off Linux)."""
    try:
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except (OSError, ValueError):
        return None
    idle = fields[3] + fields[4]  # idle + iowait
    return sum(fields) - idle, sum(fields)


def timed(fn, name: str) -> float:
    """Wall time of ``fn()``; also notes how busy the machine was (other users share it)."""
    a, t0 = _cpu_ticks(), time.perf_counter()
    fn()
    wall, b = time.perf_counter() - t0, _cpu_ticks()
    if a and b and b[1] > a[1]:
        BUSY.setdefault(name, []).append((b[0] - a[0]) / (b[1] - a[1]))
    return wall


RESUME = """
import sys, time
sys.path.insert(0, {repo!r}); sys.path.insert(0, {bench!r})
from bench_run import build_plan
from pathlib import Path
from texprep.batch import run_batch
plan = build_plan(Path({data!r}), Path({out!r}), Path({cache!r}))
t0 = time.perf_counter()
s = run_batch(plan, workers=2)
print(time.perf_counter() - t0, s["summary"]["skipped"])
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=os.environ.get("TEXPREP_DATA"), required=not os.environ.get("TEXPREP_DATA"),
                    help="the test data folder (default: $TEXPREP_DATA)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2, help="rounds; each variant's best round counts")
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-run-"))
    cluster = None
    try:
        count = iter(range(1_000_000))

        def fresh(kind: str) -> RecipePlan:  # a new output and cache folder: nothing to resume
            i = next(count)
            return build_plan(args.data, root / f"{kind}{i}", root / f"cache-{kind}{i}")

        n = len(fresh("probe").cells)
        print(f"{n} cells: {len(MODELS)} models x {len(METHODS)} methods x {len(PACKS)} packs, "
              f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
        warm = fresh("warm")
        plain_loop(replace(warm, cells=warm.cells[-2:]))  # imports and first calls: not counted
        times: dict[str, list[float]] = {"loop": [], "runner": [], "pool": [], "dask": []}
        overhead = []
        expected = None
        last_pool = None
        for _ in range(args.repeat):  # rounds interleave the variants, so each sees the same load
            plan = fresh("loop")
            times["loop"].append(timed(lambda p=plan: plain_loop(p), "loop"))
            expected = expected or outputs(plan)
            plan, summary = fresh("runner"), {}
            times["runner"].append(timed(lambda p=plan, s=summary: s.update(run_batch(p, workers=1)), "runner"))
            # the runner's own cost: wall time not spent inside a stage (hashing, records, run.json)
            in_stages = sum(st["s"] for c in summary["cells"] for st in c["timings"]["stages"])
            overhead.append((times["runner"][-1] - in_stages) / n)
            assert outputs(plan) == expected, "runner outputs differ from the loop's"
            last_pool = fresh("pool")
            times["pool"].append(timed(lambda p=last_pool: run_batch(p, workers=args.workers), "pool"))
            assert outputs(last_pool) == expected, "pool outputs differ from the loop's"
            if not args.no_dask:  # a cluster per round: idle, its processes would tax the others
                import distributed

                t0 = time.perf_counter()
                cluster = distributed.LocalCluster(n_workers=args.workers, processes=True,
                                                   threads_per_worker=1, dashboard_address=None)
                t_start = time.perf_counter() - t0
                plan = fresh("dask")
                times["dask"].append(timed(lambda p=plan, c=cluster: run_batch(p, executor="dask", scheduler=c), "dask"))
                cluster.close()
                cluster = None
                assert outputs(plan) == expected, "dask outputs differ from the loop's"
        code = RESUME.format(repo=str(REPO), bench=str(REPO / "benchmarks"), data=str(args.data),
                             out=str(last_pool.out_dir), cache=str(last_pool.ctx.cache_dir))
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        t_resume, skipped = res.stdout.split()
        t_resume = float(t_resume)
        assert int(skipped) == n, res.stdout
        best = {k: min(v) for k, v in times.items() if v}
        print(f"best of {args.repeat} rounds (all outputs byte-identical to the loop's):")
        print(f"plain loop            {best['loop']:7.2f} s")
        print(f"runner, 1 worker      {best['runner']:7.2f} s   overhead {1000 * min(overhead):6.1f} ms/cell "
              f"beyond the stages' own time (target <= 50)")
        print(f"local pool, {args.workers} workers  {best['pool']:7.2f} s   {best['loop'] / best['pool']:5.2f}x the plain loop "
              f"(target >= 1.7x; first round, which starts the forkserver: {times['pool'][0]:.2f} s)")
        print(f"resume, nothing to do {t_resume:7.2f} s   (fresh process; target <= 1 s)")
        if times["dask"]:
            print(f"dask LocalCluster     {best['dask']:7.2f} s   {best['pool'] / best['dask']:5.2f}x the local pool "
                  f"(cluster start {t_start:.2f} s not counted)")
        if BUSY:  # a 2-worker pool can only beat the loop by what the loop leaves idle
            print("all cores busy while it ran (ours and other users' work): " + ", ".join(
                f"{k} {100 * min(v):.0f}-{100 * max(v):.0f}%" for k, v in BUSY.items()))
    finally:
        if cluster is not None:
            cluster.close()
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
