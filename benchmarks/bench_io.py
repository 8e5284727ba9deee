"""Benchmark: texprep's mesh readers against ``trimesh.load`` (time, peak memory), start-up.

Files: max-planck (OBJ), stanford-bunny (OBJ), igea (binary PLY, triangle strips) from the test
data, and a 1.1M-triangle bunny (stanford-bunny subdivided twice, spherical UVs and smooth
normals) written here to a temporary OBJ (``f a/a/a``), binary PLY and glb. Each reader runs in
a fresh child process (so peak RSS is its own): time is the best of ``--repeat`` reads of the
file (warm page cache), memory is the child's peak RSS above its RSS after imports, against the
size of the arrays it returns. Then the start-up of ``texprep --help`` and the whole
``texprep unwrap --method spherical`` of the 1.1M OBJ (wall time and peak RSS) and each of its
steps (load, uv.spherical, tangents, export.glb, the summary's measure) timed on its own (with
the command's small_pages), and the part after the load as the command runs it (the summary's
measure in a thread beside tangents and export.glb, unwrap_job._run_and_measure) against the
same in order; ``texprep unwrap --help`` and the unwrap of a 730-triangle model give the
start-up of the command and of all its imports.
Goals (issue 12, docs/loading.md): OBJ <= 1.0 s, PLY <= 0.3 s, glb <= 0.2 s, memory <= 3x the
arrays; start-up <= 0.4 s; the unwrap <= 2 s and 1 GB.

    .venv/bin/python benchmarks/bench_io.py [--repeat 3] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from timing import data_root, run_with_peak

ROOT = Path(__file__).resolve().parents[1]
DATA = data_root() / "models"
PY = sys.executable
TEXPREP = str(Path(PY).with_name("texprep"))

# one read in a child: prints {"best": s, "extra_mb": peak RSS above the post-import RSS, ...}
CHILD = r"""
import json, sys, time
import numpy as np
from texprep.cli import keep_freed_memory, small_pages
small_pages(); keep_freed_memory()  # as the command's process does, for both readers
reader, path, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])
if reader == "texprep":
    from texprep.geometry.io import load_mesh
    def read():
        m = load_mesh(path)
        return [m.positions, m.indices, m.normals, m.uvs]
else:
    import trimesh
    def read():
        m = trimesh.load(path, process=False, force="mesh")
        uv = getattr(m.visual, "uv", None)
        return [m.vertices, m.faces, m.vertex_normals, uv]
def status_mb(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key):
                return int(line.split()[1]) / 1024
open("/proc/self/clear_refs", "w").write("5")  # VmHWM from here: the imports' own peak is not the read's
base = status_mb("VmRSS")
best = float("inf")
for i in range(repeat):
    t0 = time.perf_counter()
    arrays = read()
    best = min(best, time.perf_counter() - t0)
    if i == 0:  # VmHWM: ru_maxrss would start at the benchmark's own RSS (it survives exec)
        peak = status_mb("VmHWM")
        size = sum(a.nbytes for a in arrays if a is not None) / 2**20
        n_tri = len(arrays[1])
    del arrays
print(json.dumps({"best": best, "extra_mb": peak - base, "arrays_mb": size, "n_tri": n_tri}))
"""


def build_big(folder: str | Path) -> dict[str, Path]:
    """The 1.1M-triangle bunny (subdivided twice, spherical UVs, smooth normals) as OBJ, PLY, glb."""
    import trimesh

    from texprep.geometry.io import load_mesh
    from texprep.geometry.normals import smooth_normals
    from texprep.gltf import write_glb
    from texprep.types import Asset, Mesh

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    src = load_mesh(DATA / "stanford-bunny.obj")
    pos, faces = trimesh.remesh.subdivide(src.positions, src.indices)
    pos, faces = trimesh.remesh.subdivide(pos, faces)
    normals = smooth_normals(pos, faces)
    d = pos - pos.mean(axis=0)
    r = np.linalg.norm(d, axis=1)
    uv = np.column_stack([0.5 + np.arctan2(d[:, 1], d[:, 0]) / (2 * np.pi),
                          np.arccos(np.clip(d[:, 2] / r, -1, 1)) / np.pi])
    out = {"obj": folder / "bunny-1m.obj", "ply": folder / "bunny-1m.ply", "glb": folder / "bunny-1m.glb"}
    with open(out["obj"], "w") as fh:
        fh.write("# stanford-bunny subdivided twice\nmtllib bunny.mtl\no bunny\nusemtl skin\n")
        np.savetxt(fh, pos, fmt="v %.6f %.6f %.6f")
        np.savetxt(fh, uv, fmt="vt %.6f %.6f")
        np.savetxt(fh, normals, fmt="vn %.6f %.6f %.6f")
        np.savetxt(fh, np.repeat(faces + 1, 3, axis=1), fmt="f %d/%d/%d %d/%d/%d %d/%d/%d")
    vert = np.empty(len(pos), [(k, "<f4") for k in ("x", "y", "z", "nx", "ny", "nz", "s", "t")])
    for k, col in zip(vert.dtype.names, np.column_stack([pos, normals, uv]).T, strict=True):
        vert[k] = col
    face = np.empty(len(faces), [("n", "u1"), ("i", "<i4", (3,))])
    face["n"], face["i"] = 3, faces
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(pos)}\n"
        + "".join(f"property float {k}\n" for k in vert.dtype.names)
        + f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with open(out["ply"], "wb") as fh:
        fh.write(header.encode())
        fh.write(vert.tobytes())
        fh.write(face.tobytes())
    write_glb(Asset(Mesh(pos, faces, normals, uv, name="bunny")), out["glb"])
    return out


# the unwrap's steps one by one in a child, no profiler: prints {step: best s}
STEPS = r"""
import json, sys, time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from texprep.cli import keep_freed_memory, small_pages
small_pages(); keep_freed_memory()  # as the command does: the steps are the command's
from texprep import registry
from texprep.context import RunContext
from texprep.geometry.unwrap import UnwrapOptions
from texprep.unwrap_job import _measure_written, literal, unwrap_stages
model, out, repeat = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
opts = UnwrapOptions(method="spherical")
ctx = replace(RunContext(), out_dir=out.parent, name_template=literal(out.name), overwrite=True)
best = {}
for _ in range(repeat):
    asset = None
    for stage in unwrap_stages(model, out, opts):
        t = time.perf_counter()
        asset = registry.run([stage], asset, ctx)
        best[stage.name] = min(best.get(stage.name, 1e9), time.perf_counter() - t)
    for what, label in (("line", "measure (line)"), ("full", "measure (--json)")):
        t = time.perf_counter()
        _measure_written(asset, opts, 1.0, what)
        best[label] = min(best.get(label, 1e9), time.perf_counter() - t)
# after the load: in order (every stage, then the measure) against unwrap_file's order (the
# measure in a thread beside tangents and export.glb, _run_and_measure), alternating
loaded = registry.run(unwrap_stages(model, out, opts)[:1], None, ctx)
rest = unwrap_stages(model, out, opts)[1:]
split = 1 + next(i for i, s in enumerate(rest) if s.name.startswith("uv."))
for _ in range(repeat):
    t = time.perf_counter()
    done = registry.run(rest, loaded, ctx)
    _measure_written(done, opts, 1.0, "line")
    best["after load, serial"] = min(best.get("after load, serial", 1e9), time.perf_counter() - t)
    t = time.perf_counter()
    uv = registry.run(rest[:split], loaded, ctx)
    with ThreadPoolExecutor(1) as pool:
        job = pool.submit(_measure_written, uv, opts, 1.0, "line")
        registry.run(rest[split:], uv, ctx)
        job.result()
    best["after load, threaded"] = min(best.get("after load, threaded", 1e9), time.perf_counter() - t)
print(json.dumps(best))
"""


def steps_in_child(model: Path, out: Path, repeat: int) -> dict[str, float]:
    got = subprocess.run([PY, "-c", STEPS, str(model), str(out), str(repeat)],
                         capture_output=True, text=True, check=True)
    return json.loads(got.stdout.strip().splitlines()[-1])


def read_in_child(reader: str, path: Path, repeat: int) -> dict:
    got = subprocess.run([PY, "-c", CHILD, reader, str(path), str(repeat)],
                         capture_output=True, text=True, check=True)
    return json.loads(got.stdout.strip().splitlines()[-1])


def timed_command(args: list[str], repeat: int) -> tuple[float, float]:
    """(best wall time in s, peak RSS in MB) of a command run ``repeat`` times."""
    best, peak = float("inf"), 0.0
    for _ in range(repeat):
        wall, mb, proc = run_with_peak(args, stdout=subprocess.DEVNULL)
        best = min(best, wall)
        if proc.returncode != 0:
            raise SystemExit(f"{' '.join(args)} failed")
        peak = max(peak, mb)
    return best, peak


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", help="write the 1.1M files here and keep them (reused if present)")
    ap.add_argument("--build-only", help=argparse.SUPPRESS)  # the child that writes the 1.1M files
    args = ap.parse_args()
    if args.build_only:
        build_big(args.build_only)
        return
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (2 cores, shared)")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        big = {k: folder / f"bunny-1m.{k}" for k in ("obj", "ply", "glb")}
        if not all(p.exists() for p in big.values()):  # in a child: this process stays small, as
            # its children's ru_maxrss (the commands' peaks below) starts at its RSS
            subprocess.run([PY, __file__, "--build-only", str(folder)], check=True)
        files = [DATA / "max-planck.obj", DATA / "stanford-bunny.obj", DATA / "igea.ply",
                 big["obj"], big["ply"], big["glb"]]
        print(f"{'file':<22}{'MB':>6}{'tris':>11} | {'texprep s':>9} {'x arrays':>8} | "
              f"{'trimesh s':>9} {'x arrays':>8} | {'speed-up':>8}")
        for path in files:
            ours = read_in_child("texprep", path, args.repeat)
            try:
                peer = read_in_child("trimesh", path, args.repeat)
                if peer["n_tri"] != ours["n_tri"]:  # trimesh reads no faces from tristrips
                    raise ValueError(f"{peer['n_tri']} triangles")
                peer_s = f"{peer['best']:>9.3f} {peer['extra_mb'] / peer['arrays_mb']:>8.2f}"
                ratio = f"{peer['best'] / ours['best']:>7.1f}x"
            except (subprocess.CalledProcessError, ValueError) as exc:
                why = str(exc) if isinstance(exc, ValueError) else "fails"
                peer_s, ratio = f"{why:>18}", f"{'-':>8}"
            print(f"{path.name:<22}{path.stat().st_size / 1e6:>6.0f}{ours['n_tri']:>11,} | "
                  f"{ours['best']:>9.3f} {ours['extra_mb'] / ours['arrays_mb']:>8.2f} | "
                  f"{peer_s} | {ratio}")
        help_s, _ = timed_command([TEXPREP, "--help"], args.repeat)
        bare_s, _ = timed_command([PY, "-c", "import numpy"], args.repeat)
        print(f"texprep --help: {help_s:.3f} s (python -c 'import numpy': {bare_s:.3f} s, "
              f"ratio {help_s / bare_s:.2f}x)")
        cmd_s, _ = timed_command([TEXPREP, "unwrap", "--help"], args.repeat)
        tiny = DATA / "gazebo.obj"  # 730 triangles: the command is its start-up and imports
        tiny_s, _ = timed_command([TEXPREP, "unwrap", str(tiny), "--method", "spherical", "-o",
                                   str(Path(tmp) / "tiny.glb"), "--overwrite"], args.repeat)
        print(f"texprep unwrap --help: {cmd_s:.3f} s; texprep unwrap of {tiny.name} (730 tris, "
              f"every import of the command): {tiny_s:.3f} s")
        glb = Path(tmp) / "unwrap-out.glb"
        unwrap_s, unwrap_mb = timed_command(
            [TEXPREP, "unwrap", str(big["obj"]), "--method", "spherical", "-o", str(glb),
             "--overwrite"], args.repeat)
        json_s, json_mb = timed_command(
            [TEXPREP, "unwrap", str(big["obj"]), "--method", "spherical", "-o", str(glb),
             "--overwrite", "--json"], args.repeat)
        print(f"texprep unwrap --method spherical of the 1.1M OBJ: {unwrap_s:.2f} s, "
              f"peak {unwrap_mb:.0f} MB (with --json, every metric: {json_s:.2f} s, {json_mb:.0f} MB)")
        # its steps, best of --repeat each; the ratio is each step's share of the whole command
        steps = steps_in_child(big["obj"], glb, args.repeat)
        serial, threaded = steps.pop("after load, serial"), steps.pop("after load, threaded")
        print(f"  after the load: every stage then the measure {serial:.2f} s, the measure in a "
              f"thread beside tangents and export.glb (unwrap_file) {threaded:.2f} s, "
              f"ratio {serial / threaded:.2f}x")
        for name, sec in steps.items():
            print(f"  step {name:<20}{sec:>6.2f} s  {sec / unwrap_s:>5.0%} of the command")
        # the measure is hidden beside tangents and export.glb: the rest is what load and the
        # threaded part after it leave of the command
        rest = unwrap_s - steps["load"] - threaded
        print(f"  step {'start-up and rest':<20}{rest:>6.2f} s  {rest / unwrap_s:>5.0%} of the command")
    print(f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
