"""Bake benchmark on max-planck: our subdivision + displacement vs pymeshlab's Loop, and the job.

Run: python benchmarks/bench_bake.py [--data ../shared/data] [--repeat 3]
Each measurement runs in a fresh child process (wall time best of --repeat, peak RSS growth).
1. Geometry to about 1M faces (3 levels, 1.28M): ours = subdivide (numpy Loop or midpoint) +
   displace + normals + MikkTSpace tangents; peers = pymeshlab's Loop / midpoint subdivision
   alone (positions only, no UVs). Also our subdivision alone, the like-for-like comparison.
2. The job as a user sees it: `bake_file` max-planck + metal_plate (xatlas, displaced, textured
   glb). Blender is not installed here: its figure (3.42 s, 480k tris, 51.8 MB, Blender 5.0,
   from issue 9) is quoted, not measured, and the ratios are against that quote.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import resource
import sys
import tempfile
from pathlib import Path

from timing import best_of

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
BLENDER_S, BLENDER_TRIS, BLENDER_MB = 3.42, 480_000, 51.8  # issue 9, Blender 5.0 on the lead's machine


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _ours(model: str, pack: str, scheme: str, geometry_only: bool, repeat: int, q) -> None:
    from texprep import registry
    from texprep.context import RunContext

    ctx = RunContext(cache_dir=Path(tempfile.mkdtemp()), isolate=False)
    head = registry.run([registry.make("load", path=model), registry.make("material.ingest", pack=pack),
                         registry.make("uv.xatlas")], None, ctx)
    rest = [registry.make("subdivide", level=3, scheme=scheme)]
    if not geometry_only:
        rest += [registry.make("displace"), registry.make("tangents")]
    base = _rss_mb()
    out = {}

    def go():
        out["a"] = registry.run(rest, head, ctx)

    t = best_of(go, repeat)
    q.put({"s": t, "mb": _rss_mb() - base, "faces": out["a"].mesh.n_faces})


def _meshlab(model: str, scheme: str, repeat: int, q) -> None:
    import pymeshlab

    from texprep.geometry.io import load_mesh

    mesh = load_mesh(model)
    base = _rss_mb()
    out = {}

    def go():
        ms = pymeshlab.MeshSet()
        ms.add_mesh(pymeshlab.Mesh(mesh.positions, mesh.indices))
        filt = "meshing_surface_subdivision_loop" if scheme == "loop" else "meshing_surface_subdivision_midpoint"
        ms.apply_filter(filt, iterations=3, threshold=pymeshlab.PercentageValue(0))
        out["f"] = ms.current_mesh().face_number()

    t = best_of(go, repeat)
    q.put({"s": t, "mb": _rss_mb() - base, "faces": out["f"]})


def _job(model: str, pack: str, level: int, repeat: int, q) -> None:
    from texprep.bake_job import bake_file

    tmp = Path(tempfile.mkdtemp())
    base = _rss_mb()
    out = {}

    def go():
        glb = tmp / "mp.glb"
        glb.unlink(missing_ok=True)
        out["s"] = bake_file(model, glb, pack=pack, subdivide={"level": level})

    t = best_of(go, repeat)
    s = out["s"]
    q.put({"s": t, "mb": _rss_mb() - base, "faces": s["triangles"], "vertices": s["vertices"],
           "bytes": s["bytes"], "l2": s["l2_stretch"], "err": s["bake_error"]})


def _child(fn, *args):
    q = mp.get_context("spawn").Queue()
    p = mp.get_context("spawn").Process(target=fn, args=(*args, q))
    p.start()
    res = q.get()
    p.join()
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.environ.get("TEXPREP_DATA", str(REPO.parent / "shared/data")))
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    model, pack = f"{a.data}/models/max-planck.obj", f"{a.data}/textures/metal_plate"
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2 cores shared with other agents)")
    print("1. max-planck (20k faces) to 1.28M faces, best of", a.repeat)
    for scheme in ("loop", "midpoint"):
        sub = _child(_ours, model, pack, scheme, True, a.repeat)
        full = _child(_ours, model, pack, scheme, False, a.repeat)
        ml = _child(_meshlab, model, scheme, a.repeat)
        print(f"  {scheme:8s} ours subdivide alone      {sub['s']:6.2f} s {sub['mb']:7.0f} MB  {sub['faces']:,} faces")
        print(f"  {scheme:8s} ours + displace+tangents  {full['s']:6.2f} s {full['mb']:7.0f} MB")
        print(f"  {scheme:8s} pymeshlab subdivide alone {ml['s']:6.2f} s {ml['mb']:7.0f} MB  {ml['faces']:,} faces")
        print(f"  {scheme:8s} ratio pymeshlab / ours (subdivision alone) {ml['s'] / sub['s']:.2f}x; "
              f"whole bake / pymeshlab subdivision {full['s'] / ml['s']:.2f}x")
    print("2. the job: bake_file max-planck + metal_plate (xatlas, displaced, textured glb)")
    for level in (2, 3):
        j = _child(_job, model, pack, level, a.repeat)
        per_tri = j["s"] / j["faces"] * BLENDER_TRIS
        print(f"  level {level}: {j['s']:.2f} s, {j['mb']:.0f} MB RSS, {j['faces']:,} tris, {j['vertices']:,} vertices, "
              f"{j['bytes'] / 1e6:.1f} MB, L2 stretch {j['l2']:.4f}, bake RMS {j['err']['rms_fraction']:.2%} / "
              f"max {j['err']['max_fraction']:.1%} of amplitude")
        print(f"    vs Blender's quoted {BLENDER_S} s for {BLENDER_TRIS:,} tris: {BLENDER_S / per_tri:.1f}x faster per "
              f"triangle; bytes per triangle {(j['bytes'] / j['faces']) / (BLENDER_MB * 1e6 / BLENDER_TRIS):.2f} of its")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
