"""Benchmark: write a ~1M-triangle GLB with texprep vs trimesh's own GLB export.

Ours writes POSITION/NORMAL/TANGENT/TEXCOORD_0 + indices; trimesh writes the same mesh
without tangents (it cannot write them), so it has less to write. Time is the best of
``--repeat`` runs; peak memory is tracemalloc's peak (numpy allocations are traced) in a
separate run, so tracing does not slow the timed runs. Target: ours <= 1 s at 1M triangles.

    /work/venv/bin/python benchmarks/bench_gltf.py [--side 708] [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from texprep.gltf import encode_glb, gather, write_glb
from texprep.types import Asset, Mesh


def wavy_grid(side: int) -> Mesh:
    """side x side vertices, 2 (side-1)^2 triangles, a height field with analytic frames."""
    u, v = np.meshgrid(np.linspace(0, 1, side), np.linspace(0, 1, side), indexing="ij")
    z = 0.05 * np.sin(12 * u) * np.cos(9 * v)
    dzdu = 0.6 * np.cos(12 * u) * np.cos(9 * v)
    dzdv = -0.45 * np.sin(12 * u) * np.sin(9 * v)
    pos = np.column_stack([u.ravel(), v.ravel(), z.ravel()])
    tu = np.column_stack([np.ones(u.size), np.zeros(u.size), dzdu.ravel()])
    tv = np.column_stack([np.zeros(u.size), np.ones(u.size), dzdv.ravel()])
    n = np.cross(tu, tv)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    tu /= np.linalg.norm(tu, axis=1, keepdims=True)
    q = (np.arange(side - 1)[:, None] * side + np.arange(side - 1)[None, :]).ravel()
    faces = np.concatenate(
        [np.column_stack([q, q + side, q + 1]), np.column_stack([q + 1, q + side, q + side + 1])]
    )
    tangents = np.column_stack([tu, np.ones(u.size)])
    return Mesh(pos, faces, n, pos[:, :2] * 8.0, tangents, name="wavy_grid")


def measure(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """(best wall time in s, peak traced memory in MB) of ``fn``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return min(times), peak / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=708, help="grid side (708 -> ~1.0M triangles)")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    mesh = wavy_grid(args.side)
    asset = Asset(mesh)
    visual = trimesh.visual.TextureVisuals(uv=mesh.uvs)
    tm = trimesh.Trimesh(
        mesh.positions, mesh.indices, vertex_normals=mesh.normals, visual=visual, process=False
    )
    out = Path(tempfile.mkdtemp(prefix="bench_gltf_"))

    def ours_file() -> None:
        write_glb(asset, out / "ours.glb")

    def quantized_file() -> None:
        write_glb(asset, out / "quantized.glb", quantize=True)

    def trimesh_file() -> None:
        (out / "trimesh.glb").write_bytes(
            trimesh.exchange.gltf.export_glb(tm, include_normals=True)
        )

    rows = [
        ("texprep write_glb (file)", *measure(ours_file, args.repeat)),
        (
            "texprep encode_glb(gather) (bytes)",
            *measure(lambda: encode_glb(gather(asset)), args.repeat),
        ),
        ("texprep write_glb quantize=True (file)", *measure(quantized_file, args.repeat)),
        ("trimesh export_glb + write (no TANGENT)", *measure(trimesh_file, args.repeat)),
    ]
    ours_t, ours_m = rows[0][1], rows[0][2]
    size = {p.name: p.stat().st_size / 1e6 for p in out.glob("*.glb")}
    print(f"mesh: {mesh.n_vertices:,} vertices, {mesh.n_faces:,} triangles; best of {args.repeat}")
    print(f"{'writer':42} {'time s':>8} {'peak MB':>9} {'t/ours':>7} {'mem/ours':>9}")
    for name, t, m in rows:
        print(f"{name:42} {t:8.3f} {m:9.1f} {t / ours_t:7.2f} {m / ours_m:9.2f}")
    print(f"file size MB: ours {size['ours.glb']:.1f}, quantized {size['quantized.glb']:.1f}, "
          f"trimesh {size['trimesh.glb']:.1f}")
    print(f"target ours <= 1 s at 1M triangles: {'met' if ours_t <= 1.0 else 'MISSED'}")
    for p in out.glob("*.glb"):
        p.unlink()
    out.rmdir()


if __name__ == "__main__":
    main()
