"""Batch benchmark: 4 shared models x 3 projections x 2 packs (24 cells, no xatlas).

Run: python benchmarks/bench_run.py [--data DIR] [--workers 2] [--no-dask]
In one run it times, each into a fresh output and cache folder:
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


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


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
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("TEXPREP_DATA", REPO.parent / "shared" / "data")))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-run-"))
    try:
        plans = {k: build_plan(args.data, root / k, root / f"cache-{k}") for k in ("loop", "runner", "pool", "dask")}
        n = len(plans["loop"].cells)
        print(f"{n} cells: {len(MODELS)} models x {len(METHODS)} methods x {len(PACKS)} packs, {os.cpu_count()} cores")
        warm = build_plan(args.data, root / "warm", root / "cache-warm")
        plain_loop(replace(warm, cells=warm.cells[-2:]))  # imports and first calls: not counted
        t_loop = timed(lambda: plain_loop(plans["loop"]))
        expected = outputs(plans["loop"])
        t_runner = timed(lambda: run_batch(plans["runner"], workers=1))
        t_pool = timed(lambda: run_batch(plans["pool"], workers=args.workers))
        for name in ("runner", "pool"):
            assert outputs(plans[name]) == expected, f"{name} outputs differ from the loop's"
        code = RESUME.format(repo=str(REPO), bench=str(REPO / "benchmarks"), data=str(args.data),
                             out=str(root / "pool"), cache=str(root / "cache-pool"))
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        t_resume, skipped = res.stdout.split()
        t_resume = float(t_resume)
        assert int(skipped) == n, res.stdout
        print(f"plain loop            {t_loop:7.2f} s")
        print(f"runner, 1 worker      {t_runner:7.2f} s   overhead {1000 * (t_runner - t_loop) / n:6.1f} ms/cell (target <= 50)")
        print(f"local pool, {args.workers} workers  {t_pool:7.2f} s   {t_loop / t_pool:5.2f}x the plain loop (target >= 1.7x)")
        print(f"resume, nothing to do {t_resume:7.2f} s   (fresh process; target <= 1 s)")
        if not args.no_dask:
            import distributed

            t0 = time.perf_counter()
            with distributed.LocalCluster(n_workers=args.workers, processes=True, threads_per_worker=1,
                                          dashboard_address=None) as cluster:
                t_start = time.perf_counter() - t0
                t_dask = timed(lambda: run_batch(plans["dask"], executor="dask", scheduler=cluster.scheduler_address))
            assert outputs(plans["dask"]) == expected, "dask outputs differ from the loop's"
            print(f"dask LocalCluster     {t_dask:7.2f} s   {t_pool / t_dask:5.2f}x the local pool "
                  f"(cluster start {t_start:.2f} s not counted)")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
