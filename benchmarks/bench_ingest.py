"""Ingest of a 4096² pack: texprep against oiiotool doing the same conversions, in one run.

1. ARM packing alone: texprep (read, pack, write PNG) vs oiiotool's channel merge.
2. The whole pack (16-bit albedo and normal rounded to 8 bits, ARM packed, 8-bit grey maps and
   the 16-bit height copied): ``ingest_pack`` with 1 and with 2 writers vs one oiiotool command
   per converted map, one after the other (plus a copy of each passed-through file).

Run: python benchmarks/bench_ingest.py [--size 4096] [--repeat 3]
Each side runs as its own child process; wall time and the child's own peak RSS come from
wait4() in a small forking wrapper (timing.run_with_peak: a direct child's ru_maxrss would start at
this script's peak, which holds the generated 4k maps).
Sides are interleaved so machine load hits them alike: note the load average printed.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import data_root, run_with_peak

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from texprep.ingest import imageio  # noqa: E402
from texprep.ingest.channels import resample  # noqa: E402

DATA = data_root() / "textures" / "metal_plate"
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


INGEST = """
import sys
from texprep.ingest import ingest_pack
ingest_pack(sys.argv[1], sys.argv[2], workers=int(sys.argv[3]), force=True)
"""


def make_full_pack(tmp: Path, grey: list[Path], size: int) -> Path:
    """The ARM sources plus a 16-bit RGB albedo and normal and a 16-bit height, all size²."""
    pack = tmp / "pack"
    pack.mkdir()
    for path, m in zip(grey, MAPS, strict=True):
        shutil.copyfile(path, pack / f"big_{m}_4k.png")
    for src, role in (("metal_plate_nor_gl_1k.jpg", "nor_gl"), ("metal_plate_nor_gl_1k.jpg", "diff")):
        rgb = imageio.read(DATA / src, channels=3)[0]
        imageio.write(pack / f"big_{role}_4k.png", resample(rgb.astype(np.uint16) * 257, size, size))
    height = imageio.read(DATA / "metal_plate_disp_1k.png", channels=1)[0]
    imageio.write(pack / "big_disp_4k.png", resample(height, size, size))
    return pack


def peer_commands(tool: str, pack: Path, out: Path) -> list[list[str]]:
    """oiiotool producing the outputs ingest_pack writes for ``pack`` (copies with cp)."""
    g = [str(pack / f"big_{m}_4k.png") for m in MAPS]
    cmds = [[tool, str(pack / "big_diff_4k.png"), "-d", "uint8", "-o", str(out / "albedo.png")],
            [tool, str(pack / "big_nor_gl_4k.png"), "-d", "uint8", "-o", str(out / "normal.png")],
            [tool, *g, "--chappend:n=3", "--chnames", "R,G,B", "-d", "uint8", "-o", str(out / "arm.png")]]
    return cmds + [["cp", f, str(out)] for f in (*g, str(pack / "big_disp_4k.png"))]


def run_all(cmds: list[list[str]]) -> tuple[float, float]:
    """Commands one after the other: (total wall seconds, largest peak RSS MiB)."""
    t0, peak = time.perf_counter(), 0.0
    for cmd in cmds:
        peak = max(peak, run(cmd)[1])
    return time.perf_counter() - t0, peak


def run(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS MiB) of one child process."""
    wall, mb, proc = run_with_peak(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    if proc.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{proc.stderr.decode()}")
    return wall, mb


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
    whole_pack(tool, args.size, args.repeat)


def whole_pack(tool: str, size: int, repeat: int) -> None:
    with tempfile.TemporaryDirectory(prefix="bench-ingest-") as t:
        tmp = Path(t)
        pack = make_full_pack(tmp, make_pack(tmp, size), size)
        (tmp / "peer").mkdir()
        sides = {f"texprep {w} writer{'s' if w > 1 else ''}": (lambda w=w: run(
            [sys.executable, "-c", INGEST, str(pack), str(tmp / f"out{w}"), str(w)])) for w in (1, 2)}
        sides["oiiotool + cp"] = lambda: run_all(peer_commands(tool, pack, tmp / "peer"))
        results = {k: [] for k in sides}
        for _ in range(repeat):
            for k, side in sides.items():
                results[k].append(side())
        same = all((tmp / "out1" / p.name).read_bytes() == p.read_bytes()
                   for p in (tmp / "out2").iterdir() if p.name != ".texprep-output.json")
    print(f"\nwhole pack: 6 maps of {size}x{size} (albedo, normal 16-bit RGB; 3 grey; 16-bit height), best of {repeat}")
    print(f"{'side':<18} {'wall s':>8} {'peak RSS MiB':>13}")
    for k, v in results.items():
        print(f"{k:<18} {min(w for w, _ in v):>8.2f} {max(m for _, m in v):>13.1f}")
    best = {k: min(w for w, _ in v) for k, v in results.items()}
    print(f"time ratio texprep(2)/oiiotool = {best['texprep 2 writers'] / best['oiiotool + cp']:.2f}; "
          f"2 writers / 1 = {best['texprep 2 writers'] / best['texprep 1 writer']:.2f}; same bytes: {same}; "
          f"load average {open('/proc/loadavg').read().split()[0]}")


if __name__ == "__main__":
    main()
