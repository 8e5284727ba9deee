"""Time compute_tangents on a ~1.3M-triangle icosphere against the WASM reference in node.

usage: python benchmarks/bench_tangents.py [--subdivisions 8] [--faces N] [--repeat 3]
       python benchmarks/bench_tangents.py --model /tmp/h12/big/bunny-1m.obj [--method spherical]

--faces keeps only the first N faces (e.g. 1000000 for the 1M-triangle target); --model times a
model file after ``uv.METHOD`` instead (what the tangents stage of ``texprep unwrap`` gets). The
timings are best-of-repeat wall clock, so note the machine's load (printed) when comparing runs.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import trimesh
from timing import best_of

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from mikk_reference import compare, reference_corner_tangents  # noqa: E402

from texprep.geometry.tangents import compute_tangents, corner_tangents  # noqa: E402
from texprep.types import Mesh  # noqa: E402


def sphere_mesh(subdivisions: int) -> Mesh:
    """Icosphere with a spherical (longitude, latitude) uv, no seam split (wrap-around faces too)."""
    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    p = np.asarray(ico.vertices, float)
    u = 0.5 + np.arctan2(p[:, 1], p[:, 0]) / (2 * np.pi)
    v = 0.5 + np.arcsin(np.clip(p[:, 2], -1, 1)) / np.pi
    return Mesh(p, np.asarray(ico.faces), normals=p, uvs=np.column_stack([u, v]), name="icosphere")



def unwrapped(model: str, method: str) -> Mesh:
    """The mesh the tangents stage of ``texprep unwrap MODEL --method METHOD`` gets."""
    from texprep.geometry.io import load_mesh
    from texprep.unwrap_job import unwrap

    mesh = unwrap(load_mesh(model), method, tangents=False).mesh
    return mesh.replace(uvs1=None, source_vertex=None, tangents=None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--subdivisions", type=int, default=8)
    ap.add_argument("--faces", type=int, default=None, help="keep only the first N faces")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--model", default=None, help="a model file, unwrapped with --method first")
    ap.add_argument("--method", default="spherical")
    args = ap.parse_args()
    mesh = sphere_mesh(args.subdivisions) if args.model is None else unwrapped(args.model, args.method)
    if args.faces is not None:
        mesh = mesh.replace(indices=mesh.indices[: args.faces])
    uv_gltf = np.column_stack([mesh.uvs[:, 0], 1 - mesh.uvs[:, 1]])
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    t_ours = best_of(lambda: compute_tangents(mesh), args.repeat)
    t_corner = best_of(
        lambda: corner_tangents(mesh.positions, mesh.normals, uv_gltf, mesh.indices), args.repeat
    )
    t0 = time.perf_counter()
    ref, wasm_ms = reference_corner_tangents(mesh.positions, mesh.normals, uv_gltf, mesh.indices)
    t_node = time.perf_counter() - t0
    stats = compare(corner_tangents(mesh.positions, mesh.normals, uv_gltf, mesh.indices), ref)
    rows = [
        ("compute_tangents (numpy, per-vertex glTF)", t_ours),
        ("corner_tangents (numpy, per corner)", t_corner),
        ("mikktspace wasm, generateTangents only", wasm_ms / 1000),
        ("mikktspace wasm, node process incl. I/O", t_node),
    ]
    print(f"mesh: {mesh.n_faces:,} triangles, {mesh.n_vertices:,} vertices (best of {args.repeat})")
    print(f"load average before timing: {load}; {os.cpu_count()} cpus")
    print(f"{'what':<44} {'seconds':>8} {'vs wasm':>8}")
    for name, sec in rows:
        print(f"{name:<44} {sec:8.3f} {sec / (wasm_ms / 1000):8.2f}")
    print(
        f"agreement: mean {stats['mean']:.2e} deg, p99 {stats['p99']:.2e} deg, "
        f"same w {stats['same_w'] * 100:.3f} %"
    )


if __name__ == "__main__":
    main()
