"""ARM packing of a 4096² pack: texprep (read, pack, write PNG) vs oiiotool's channel merge.

Run: python benchmarks/bench_ingest.py [--size 4096] [--repeat 3]
Each side runs as its own child process; wall time and the child's peak RSS come from wait4().
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from texprep.ingest import imageio  # noqa: E402
from texprep.ingest.channels import resample  # noqa: E402

DATA = Path(os.environ.get("TEXPREP_DATA", REPO.parent / "shared" / "data")) / "textures" / "metal_plate"
MAPS = ("ao", "rough", "metal")

OURS = """
import sys
from texprep.ingest import imageio
from texprep.ingest.channels import pack_arm
from concurrent.futures import ThreadPoolExecutor
srcs = sys.argv[1:4]
with ThreadPoolExecutor(3) as pool:  # the same parallel read ingest's ARM writer would do
    ao, rough, metal = pool.map(lambda p: imageio.read(p)[0], srcs)
imageio.write(sys.argv[4], pack_arm(ao, rough, metal))
"""


def oiiotool() -> str:
    here = Path(sys.executable).with_name("oiiotool")
    found = str(here) if here.exists() else shutil.which("oiiotool")
    if not found:
        sys.exit("oiiotool not found next to python or on PATH")
    return found


def make_pack(tmp: Path, size: int) -> list[Path]:
    paths = []
    for m in MAPS:
        src = imageio.read(DATA / f"metal_plate_{m}_1k.jpg")[0]
        paths.append(imageio.write(tmp / f"big_{m}_4k.png", resample(src[..., 0], size, size)))
    return paths


def run(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS MiB) of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{proc.stderr.read().decode()}")
    return wall, usage.ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--size", type=int, default=4096)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    tool = oiiotool()
    with tempfile.TemporaryDirectory(prefix="bench-ingest-") as t:
        tmp = Path(t)
        srcs = make_pack(tmp, args.size)
        ours_out, tool_out = tmp / "arm_texprep.png", tmp / "arm_oiiotool.png"
        ours_cmd = [sys.executable, "-c", OURS, *map(str, srcs), str(ours_out)]
        tool_cmd = [tool, *map(str, srcs), "--chappend:n=3", "--chnames", "R,G,B", "-d", "uint8", "-o", str(tool_out)]
        results = {"texprep": [], "oiiotool": []}
        for _ in range(args.repeat):  # interleaved so machine load hits both alike
            results["texprep"].append(run(ours_cmd))
            results["oiiotool"].append(run(tool_cmd))
        a, b = imageio.read(ours_out)[0], imageio.read(tool_out)[0]
        same = a.shape == b.shape and bool(np.array_equal(a, b))
        sizes = {k: p.stat().st_size / 2**20 for k, p in (("texprep", ours_out), ("oiiotool", tool_out))}
    best = {k: (min(w for w, _ in v), max(m for _, m in v)) for k, v in results.items()}
    print(f"ARM pack of 3 x {args.size}x{args.size} 8-bit grey PNG -> RGB PNG, best of {args.repeat}")
    print(f"{'tool':<10} {'wall s':>8} {'peak RSS MiB':>13} {'out MiB':>8}")
    for k, (w, m) in best.items():
        print(f"{k:<10} {w:>8.2f} {m:>13.1f} {sizes[k]:>8.1f}")
    ratio = best["texprep"][0] / best["oiiotool"][0]
    print(f"time ratio texprep/oiiotool = {ratio:.2f} ({'OK' if ratio <= 1.0 else 'SLOWER'}); identical pixels: {same}")


if __name__ == "__main__":
    main()
