"""Unwrap benchmark: time and peak memory per method, tangents and glb writing, vs raw xatlas.

Run: python benchmarks/bench_unwrap.py [--data DIR] [--xatlas-1m]
Each measurement runs in a fresh child process; peak memory is the kernel's peak RSS (VmHWM,
reset just before the step) above the RSS at its start, so it covers native memory too; for
isolated xatlas the grandchild's whole peak RSS is added. Targets at 1M triangles:
spherical and cylindrical <= 0.5 s, tangents <= 1 s, glb writing <= 1 s.

Stage mode: python benchmarks/bench_unwrap.py --stages MODEL [--against CHECKOUT] [--rounds N]
times the uv stages (uv.spherical, uv.cylindrical, uv.box) in process on MODEL as the command
loads it (numpy's huge pages off, as the CLI has them): the first call and the best of four
per child process. With --against (an older checkout, e.g. a git worktree of HEAD) the old
and this code run in alternating child processes and the ratios new / old are printed.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import reset_peak, status_mb

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _child(npz: str, task: str, queue) -> None:
    import texprep.geometry.unwrap as uw
    from texprep.context import RunContext
    from texprep.types import Mesh

    d = np.load(npz)
    mesh = Mesh(d["positions"], d["indices"], normals=d["normals"], name=Path(npz).stem)
    prepared = None
    if task in ("tangents", "glb"):
        from texprep.unwrap_job import unwrap

        prepared = unwrap(mesh, "spherical", tangents=(task == "glb"))
        split = prepared.mesh
    base = reset_peak()
    t0 = time.perf_counter()
    if task == "raw-xatlas":
        import xatlas

        xatlas.parametrize(mesh.positions.astype(np.float32), mesh.indices.astype(np.uint32))
    elif task == "tangents":
        from texprep.geometry.tangents import compute_tangents

        compute_tangents(split)
    elif task == "glb":
        from texprep.gltf import write_glb

        with tempfile.TemporaryDirectory() as tmp:
            write_glb(prepared, Path(tmp) / "out.glb")
    elif task == "xatlas-isolated":
        uw.project(mesh, uw.UnwrapOptions(method="xatlas"), ctx=RunContext(isolate=True))
    else:
        uw.project(mesh, uw.UnwrapOptions(method=task), ctx=RunContext(isolate=False))
    dt = time.perf_counter() - t0
    peak = status_mb("VmHWM") - base  # what the step added on top of the loaded inputs
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0  # isolated xatlas
    queue.put((dt, peak + child))


def measure(npz: Path, task: str) -> tuple[float, float] | str:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_child, args=(str(npz), task, q))
    p.start()
    p.join()
    if p.exitcode != 0:
        return f"crashed ({p.exitcode})"
    return q.get()


def prepare(data: Path, workdir: Path) -> list[tuple[str, Path, int]]:
    import trimesh

    from texprep.geometry.io import load_mesh

    out = []
    models = {
        "spot": data / "models/spot/spot_triangulated.obj",
        "max-planck": data / "models/max-planck.obj",
        "stanford-bunny": data / "models/stanford-bunny.obj",
    }
    for name, path in models.items():
        m = load_mesh(path)
        npz = workdir / f"{name}.npz"
        np.savez(npz, positions=m.positions, indices=m.indices, normals=m.normals)
        out.append((name, npz, m.n_faces))
    bunny = trimesh.load(models["stanford-bunny"], force="mesh", process=True)
    v, f = bunny.vertices, bunny.faces
    for _ in range(2):
        v, f = trimesh.remesh.subdivide(v, f)
    big = trimesh.Trimesh(v, f, process=False)
    npz = workdir / "bunny-1M.npz"
    np.savez(npz, positions=big.vertices, indices=big.faces, normals=big.vertex_normals)
    out.append(("bunny-1M (subdivided)", npz, len(f)))
    return out


STAGE_METHODS = ("spherical", "cylindrical", "box")
STAGE_REPEAT = 4  # calls per child: the first is the command's, the best is the least disturbed


def _stage_child(model: str, methods: str, code: str) -> None:
    """Print {method: [seconds per call]} for the uv stages on ``model``, importing ``code``'s texprep."""
    import json

    # an editable install's finder wins over sys.path: drop it so ``code``'s texprep is the one
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
    sys.path.insert(0, code)
    import texprep
    from texprep import registry
    from texprep.cli import small_pages
    from texprep.context import RunContext
    from texprep.geometry.unwrap import UnwrapOptions
    from texprep.select import uv_stage

    assert Path(texprep.__file__).resolve().is_relative_to(Path(code).resolve()), texprep.__file__
    small_pages()
    ctx = RunContext()
    asset = registry.run([registry.make("load", path=Path(model))], None, ctx)
    times = {}
    for method in methods.split(","):
        stage = [uv_stage(UnwrapOptions(method=method))]
        times[method] = []
        for _ in range(STAGE_REPEAT):
            t0 = time.perf_counter()
            registry.run(stage, asset, ctx)
            times[method].append(time.perf_counter() - t0)
    print(json.dumps(times))


def stage_bench(model: Path, against: Path | None, rounds: int) -> None:
    """Alternate child processes of this code (and ``against``'s) and print the best figures."""
    import json
    import subprocess

    codes = {"new": REPO} | ({"old": against} if against else {})
    runs: dict[str, list[dict]] = {k: [] for k in codes}
    loads = []
    for _ in range(rounds):
        for name, code in codes.items():
            out = subprocess.run([sys.executable, __file__, "--stage-child", str(model), ",".join(STAGE_METHODS),
                                  str(code)], capture_output=True, text=True, check=True).stdout
            runs[name].append(json.loads(out.splitlines()[-1]))
            loads.append(Path("/proc/loadavg").read_text().split()[0])
    print(f"{model.name}: {rounds} rounds x {STAGE_REPEAT} calls per child; load average {', '.join(loads)}")
    # a child's speed varies with the machine's load as a whole: the median child's best is shown too
    cols = ("first call", "best", "median child's best")
    head = " | ".join(cols) + (" | " + " | ".join(f"old {c}" for c in cols) + " | ratios" if against else "")
    print(f"| stage | {head} |")
    print("|---|" + "---:|" * (len(cols) * (2 if against else 1) + (1 if against else 0)))
    for method in STAGE_METHODS:
        fig = {k: (min(r[method][0] for r in v), min(min(r[method]) for r in v),
                   float(np.median([min(r[method]) for r in v]))) for k, v in runs.items()}
        row = f"| uv.{method} | " + " | ".join(f"{x:.3f}" for x in fig["new"])
        if against:
            row += " | " + " | ".join(f"{x:.3f}" for x in fig["old"])
            row += " | " + " / ".join(f"{n / o:.2f}" for n, o in zip(fig["new"], fig["old"], strict=True))
        print(row + " |")


def main() -> None:
    if len(sys.argv) == 5 and sys.argv[1] == "--stage-child":
        _stage_child(*sys.argv[2:])
        return
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--data", default=os.environ.get("TEXPREP_DATA"), required=not os.environ.get("TEXPREP_DATA"),
                    help="the test data folder (default: $TEXPREP_DATA)")
    ap.add_argument("--xatlas-1m", action="store_true", help="also run xatlas on the 1M mesh (many minutes)")
    ap.add_argument("--exact-memory", action="store_true",
                    help="fixed glibc mmap thresholds: exact per-step peaks, but times then include page faults")
    ap.add_argument("--stages", metavar="MODEL", help="time the uv stages in process on MODEL (see above)")
    ap.add_argument("--against", metavar="CHECKOUT", help="with --stages: an older checkout to alternate with")
    ap.add_argument("--rounds", type=int, default=5, help="with --stages: child processes per code")
    args = ap.parse_args()
    if args.stages:
        stage_bench(Path(args.stages), Path(args.against) if args.against else None, args.rounds)
        return
    if args.exact_memory:  # freed big arrays go back to the OS, so each step's peak is its own
        os.environ["MALLOC_MMAP_THRESHOLD_"] = "131072"
        os.environ["MALLOC_TRIM_THRESHOLD_"] = "131072"
    tasks = ["spherical", "cylindrical", "box", "xatlas", "xatlas-isolated", "raw-xatlas", "tangents", "glb"]
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for name, npz, nf in prepare(Path(args.data), Path(tmp)):
            for task in tasks:
                if not args.xatlas_1m and nf > 500_000 and "xatlas" in task:
                    continue
                res = measure(npz, task)
                rows.append((name, nf, task, res))
                cell = res if isinstance(res, str) else f"{res[0]:8.3f} s {res[1]:8.1f} MB"
                print(f"{name:24s} {nf:>9d} {task:12s} {cell}", flush=True)
    print()
    print("| model | triangles | step | time (s) | peak MB | vs raw xatlas |")
    print("|---|---:|---|---:|---:|---:|")
    raw = {(r[0]): r[3] for r in rows if r[2] == "raw-xatlas" and not isinstance(r[3], str)}
    for name, nf, task, res in rows:
        if isinstance(res, str):
            print(f"| {name} | {nf} | {task} | {res} | | |")
            continue
        ratio = f"{res[0] / raw[name][0]:.3f}x" if name in raw and task != "raw-xatlas" else ""
        print(f"| {name} | {nf} | {task} | {res[0]:.3f} | {res[1]:.1f} | {ratio} |")


if __name__ == "__main__":
    main()
