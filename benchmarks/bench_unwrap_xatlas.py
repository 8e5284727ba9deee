"""Benchmark: texprep's xatlas wrapper vs raw ``xatlas.parametrize``, time and peak memory.

Each (model, mode) runs in a fresh interpreter so peak RSS is that run's own:
  raw       xatlas.parametrize in process (what anyone would call)
  inproc    texprep xatlas_layout(isolate=False): same native work + our UV correction
  isolated  texprep xatlas_layout(isolate=True): + the child process (the default)
isolated - inproc is the isolation overhead. Meshes are loaded with trimesh directly.

    python benchmarks/bench_unwrap_xatlas.py [--data DIR] [--models a.obj b.obj] [--modes ...]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

MODELS = ["spot/spot_triangulated.obj", "max-planck.obj", "stanford-bunny.obj"]
MODES = ["raw", "inproc", "isolated"]
DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def _rss_mib() -> float:
    """Current resident set size of this process (Linux /proc)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _peak_mib(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 1024  # ru_maxrss is KiB on Linux


def run_one(mode: str, path: Path) -> dict:
    """One measurement in this process; printed as JSON for the driver."""
    import numpy as np
    import trimesh

    tm = trimesh.load(path, process=False, force="mesh")
    positions, faces = np.asarray(tm.vertices), np.asarray(tm.faces)
    if mode == "raw":
        import xatlas

        pos32, idx32 = positions.astype(np.float32), faces.astype(np.uint32)
        call = lambda: xatlas.parametrize(pos32, idx32)  # noqa: E731
        charts = None
    else:
        from texprep.geometry.xatlas_unwrap import xatlas_layout
        from texprep.types import Mesh

        mesh = Mesh(positions, faces, name=path.name)
        call = lambda: xatlas_layout(mesh, isolate=(mode == "isolated"))  # noqa: E731
    base = _rss_mib()
    t0 = time.perf_counter()
    out = call()
    seconds = time.perf_counter() - t0
    if mode != "raw":
        charts = out.stats["n_charts"]
    n_out = len(out[0]) if mode == "raw" else len(out.uv)
    peak_self, peak_child = _peak_mib(resource.RUSAGE_SELF), _peak_mib(resource.RUSAGE_CHILDREN)
    return {
        "mode": mode, "model": path.name, "faces": int(len(faces)), "seconds": seconds,
        "rss_before_mib": base, "peak_self_mib": peak_self,
        "peak_child_mib": peak_child if mode == "isolated" else 0.0,
        "out_vertices": int(n_out), "charts": charts,
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("TEXPREP_DATA", DEFAULT_DATA)))
    ap.add_argument("--models", nargs="+", default=MODELS)
    ap.add_argument("--modes", nargs="+", default=MODES, choices=MODES)
    ap.add_argument("--json", type=Path, help="also write the rows here")
    ap.add_argument("--one", nargs=2, metavar=("MODE", "PATH"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(run_one(args.one[0], Path(args.one[1]))))
        return
    rows = []
    head = f"{'model':24} {'faces':>7} {'mode':9} {'time s':>8} {'peak MiB':>9} {'+child':>7} {'delta MiB':>9} {'charts':>6}"
    print(head)
    for model in args.models:
        for mode in args.modes:
            cmd = [sys.executable, __file__, "--one", mode, str(args.data / "models" / model)]
            row = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
            rows.append(row)
            total = row["peak_self_mib"] + row["peak_child_mib"]
            print(
                f"{row['model']:24} {row['faces']:>7} {mode:9} {row['seconds']:>8.2f} "
                f"{row['peak_self_mib']:>9.0f} {row['peak_child_mib']:>7.0f} "
                f"{total - row['rss_before_mib']:>9.0f} {row['charts'] or '':>6}",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
