"""Bake benchmark on max-planck: our subdivision + displacement vs pymeshlab's Loop, and the job.

Run: python benchmarks/bench_bake.py [--data DIR (default $TEXPREP_DATA)] [--repeat 3]
Each measurement runs in a fresh child process (wall time best of --repeat, peak RSS growth).
1. Geometry to about 1M faces (3 levels, 1.28M): ours = subdivide (numpy Loop or midpoint) +
   displace + normals + MikkTSpace tangents; peers = pymeshlab's Loop / midpoint subdivision
   alone (positions only, no UVs). Also our subdivision alone, the like-for-like comparison.
2. The job as a user sees it: `texprep bake max-planck.obj --pack metal_plate --method atlas
   --subdivide auto --max-faces 480000`, the whole command in a fresh process (start-up
   included), with the pack cache cold (a new $XDG_CACHE_HOME: the pack is ingested) and warm
   (the ingested pack reused), quantized (the default) and --no-quantize. The command runs as
   an installed one does: bytecode compiled first, PYTHONDONTWRITEBYTECODE dropped (timing.py). Then the same job in
   process with each stage timed (registry progress timestamps; `measure` = the unwrap's L2; `export.glb` includes the
   displaced surface's L2, measured in a thread beside it).
   Blender is not installed here: its figure (3.42 s, 480k tris, 51.8 MB, Blender 5.0, from
   issue 9) is quoted, not measured, and the ratios are against that quote.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from timing import best_of, installed_like_env, machine_reference, reset_peak, status_mb

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
BLENDER_S, BLENDER_TRIS, BLENDER_MB = 3.42, 480_000, 51.8  # issue 9, Blender 5.0 on the lead's machine


def _ours(model: str, pack: str, scheme: str, geometry_only: bool, repeat: int, q) -> None:
    from texprep import registry
    from texprep.context import RunContext

    ctx = RunContext(cache_dir=Path(tempfile.mkdtemp()), isolate=False)
    head = registry.run([registry.make("load", path=model), registry.make("material.ingest", pack=pack),
                         registry.make("uv.atlas")], None, ctx)
    rest = [registry.make("subdivide", level=3, scheme=scheme)]
    if not geometry_only:
        rest += [registry.make("displace"), registry.make("tangents")]
    base = reset_peak()
    out = {}

    def go():
        out["a"] = registry.run(rest, head, ctx)

    t = best_of(go, repeat)
    q.put({"s": t, "mb": status_mb("VmHWM") - base, "faces": out["a"].mesh.n_faces})


def _meshlab(model: str, scheme: str, repeat: int, q) -> None:
    import pymeshlab

    from texprep.geometry.io import load_mesh

    mesh = load_mesh(model)
    base = reset_peak()
    out = {}

    def go():
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(mesh.positions, mesh.indices))
        filt = "meshing_surface_subdivision_loop" if scheme == "loop" else "meshing_surface_subdivision_midpoint"
        ms.apply_filter(filt, iterations=3, threshold=pymeshlab.PercentageValue(0))
        out["f"] = ms.current_mesh().face_number()

    t = best_of(go, repeat)
    q.put({"s": t, "mb": status_mb("VmHWM") - base, "faces": out["f"]})


JOB_ARGS = ["--method", "atlas", "--subdivide", "auto", "--max-faces", "480000"]


def _job_cli(model: str, pack: str, cache: Path, quantize: bool, repeat: int) -> tuple[float, float, dict]:
    """Best wall time and best CPU time (user + sys: less moved by other agents' load) of the whole
    command in a fresh interpreter; ``cache`` None = cold each run."""
    out = Path(tempfile.mkdtemp()) / "mp.glb"
    best, cpu, summary = float("inf"), float("inf"), {}
    for _ in range(repeat):
        env = {**installed_like_env(REPO / "texprep"), "XDG_CACHE_HOME": str(cache or tempfile.mkdtemp())}
        cmd = [sys.executable, "-m", "texprep", "bake", model, "--pack", pack, *JOB_ARGS, "-o", str(out),
               "--overwrite", "--json", "--quantize" if quantize else "--no-quantize"]
        r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600, check=True)
        best = min(best, time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = min(cpu, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
        summary = json.loads(proc.stdout)
    return best, cpu, summary


def _job_stages(model: str, pack: str, cache: str, repeat: int, q) -> None:
    """Stage times of the job in process (warm pack cache), from the run with the least total."""
    os.environ["XDG_CACHE_HOME"] = cache
    from texprep.bake_job import bake_file

    out = Path(tempfile.mkdtemp()) / "mp.glb"
    best: dict = {}
    for _ in range(repeat):
        marks: list = []
        t0 = time.perf_counter()
        bake_file(model, out, pack=pack, method="atlas", subdivide={"level": "auto", "max_faces": 480000},
                  overwrite=True, progress=lambda msg, marks=marks: marks.append((msg, time.perf_counter())))
        end = time.perf_counter()
        stages = {"(before load)": marks[0][1] - t0}
        for (name, t), t_next in zip(marks, [t for _, t in marks[1:]] + [end], strict=True):
            stages[name] = t_next - t
        total = end - t0
        if not best or total < best["total"]:
            best = {"total": total, "stages": stages}
    q.put(best)


def _child(fn, *args):
    q = mp.get_context("spawn").Queue()
    p = mp.get_context("spawn").Process(target=fn, args=(*args, q))
    p.start()
    res = q.get()
    p.join()
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.environ.get("TEXPREP_DATA"), required=not os.environ.get("TEXPREP_DATA"),
                    help="the test data folder (default: $TEXPREP_DATA)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--job-only", action="store_true", help="only part 2, the user's job")
    a = ap.parse_args()
    model, pack = f"{a.data}/models/max-planck.obj", f"{a.data}/textures/metal_plate"
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2 cores shared with other agents)")
    print("1. max-planck (20k faces) to 1.28M faces, best of", a.repeat)
    for scheme in () if a.job_only else ("loop", "midpoint"):
        sub = _child(_ours, model, pack, scheme, True, a.repeat)
        full = _child(_ours, model, pack, scheme, False, a.repeat)
        ml = _child(_meshlab, model, scheme, a.repeat)
        print(f"  {scheme:8s} ours subdivide alone      {sub['s']:6.2f} s {sub['mb']:7.0f} MB  {sub['faces']:,} faces")
        print(f"  {scheme:8s} ours + displace+tangents  {full['s']:6.2f} s {full['mb']:7.0f} MB")
        print(f"  {scheme:8s} pymeshlab subdivide alone {ml['s']:6.2f} s {ml['mb']:7.0f} MB  {ml['faces']:,} faces")
        print(f"  {scheme:8s} ratio pymeshlab / ours (subdivision alone) {ml['s'] / sub['s']:.2f}x; "
              f"whole bake / pymeshlab subdivision {full['s'] / ml['s']:.2f}x")
    print("2. the job: texprep bake max-planck --pack metal_plate", " ".join(JOB_ARGS), "- best of", a.repeat)
    warm = Path(tempfile.mkdtemp())
    _job_cli(model, pack, warm, True, 1)  # fills the warm cache
    for label, cache, quantize in (("cold cache", None, True), ("warm cache", warm, True),
                                   ("warm, --no-quantize", warm, False)):
        t, cpu, s = _job_cli(model, pack, cache, quantize, a.repeat)
        per_tri_bytes = (s["bytes"] / s["triangles"]) / (BLENDER_MB * 1e6 / BLENDER_TRIS)
        print(f"  {label:20s} {t:5.2f} s, CPU {cpu:5.2f} s (Blender / ours {BLENDER_S / t:.2f}x; target >= 3x, "
              f"<= {BLENDER_S / 3:.2f} s)  "
              f"{s['bytes'] / 1e6:5.1f} MB = {s['bytes'] / (BLENDER_MB * 1e6):.3f} of Blender's file, "
              f"{per_tri_bytes:.3f} of its bytes per triangle (target <= 0.333)")
    print(f"  {s['triangles']:,} tris, {s['vertices']:,} vertices, level {s['level']}; "
          f"L2 stretch: unwrap (atlas charts, before displacement) {s['l2_stretch']['unwrap']:.4f}, "
          f"displaced surface {s['l2_stretch']['displaced']:.4f}; bake RMS {s['bake_error']['rms_fraction']:.2%} / "
          f"max {s['bake_error']['max_fraction']:.1%} of amplitude")
    _, _, sq = _job_cli(model, pack, warm, True, 1)
    qz = sq["quantization"]
    print(f"  quantization error: position {qz['position_fraction']:.2e} of the model size, UV "
          f"{qz.get('uv_max_texels', float('nan')):.4f} texels at {qz.get('texture_size')}, normal "
          f"{qz['normal_max_deg']:.3f} deg, tangent {qz['tangent_max_deg']:.3f} deg")
    st = _child(_job_stages, model, pack, str(warm), a.repeat)
    print(f"  in process, warm cache: {st['total']:.2f} s; stages: "
          + ", ".join(f"{n} {t:.3f}" for n, t in st["stages"].items()))
    print(f"load average at end: {os.getloadavg()[0]:.2f}; machine yardstick: python -c 'import numpy' "
          f"{machine_reference():.3f} s (0.090 s on a fast hour)")


if __name__ == "__main__":
    main()
