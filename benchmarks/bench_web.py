"""Web output against the anchor: `texprep optimize` vs `gltf-transform optimize` on the same files.

Run: python benchmarks/bench_web.py [--data DIR (default $TEXPREP_DATA)] [--repeat 1] [--cache ~/.cache/texprep-bench]

Inputs (all from TEXPREP_DATA / --data):
1. bake: spot_triangulated.obj baked with a 2K pack (denim_fabric's 1K maps Lanczos-upscaled to
   2048 x 2048 PNG/JPEG, as written here), `texprep bake --subdivide 2` (93,696 triangles) —
   the issue's "100k-triangle model baked with a 2K pack";
2. gltf-reference/DamagedHelmet.glb;
3. models/polyhaven/metal_tool_chest/metal_tool_chest_1k.gltf (+ .bin + JPEG textures).
For each: `texprep optimize IN -o OUT` (defaults: meshopt + quantization + WebP) and
`gltf-transform optimize IN OUT --compress meshopt --texture-compress webp` (npm
@gltf-transform/cli 4.5.1, installed into --cache on first run), each a whole command in a fresh
process, wall time best of --repeat; bytes; glTF-Validator errors (tools/node); and the look:
SSIM (Wang et al. 2004: Gaussian window sigma 1.5, on luma, C1 = (0.01 L)^2, C2 = (0.03 L)^2) of
`texprep render` (pbr, 512 px) of each output against the render of the uncompressed input, at
the front, left and three-quarter views. Targets: texprep's bytes <= glTF-Transform's, SSIM >= 0.98
at every view, texprep faster. The machine is shared (2 cores, other agents): say so with figures.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
GT_VERSION = "4.5.1"
VIEWS = ("front", "left", "three-quarter")


def gltf_transform(cache: Path) -> Path:
    """The gltf-transform binary in ``cache`` (npm-installed there on first use, never in the repo)."""
    binary = cache / "gltf-transform" / "node_modules" / ".bin" / "gltf-transform"
    if not binary.exists():
        subprocess.run(["npm", "install", "--prefix", str(cache / "gltf-transform"),
                        f"@gltf-transform/cli@{GT_VERSION}", "--no-audit", "--no-fund"], check=True)
    return binary


def upscaled_pack(src: Path, out: Path, size: int = 2048) -> Path:
    """``src``'s maps resized to ``size`` (Lanczos), names with 2k for 1k, same formats."""
    from PIL import Image

    out.mkdir(parents=True, exist_ok=True)
    for f in sorted(src.iterdir()):
        target = out / f.name.replace("_1k", "_2k")
        if target.exists():
            continue
        with Image.open(f) as im:
            big = im.resize((size, size), Image.Resampling.LANCZOS)
            big.save(target, quality=95) if f.suffix == ".jpg" else big.save(target)
    return out


def timed(cmd: list[str], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t)
    return best


def validator_errors(paths: list[Path]) -> list[int]:
    node = REPO / "tools" / "node"
    proc = subprocess.run(["node", str(node / "validate.mjs"), *map(str, paths)], cwd=node,
                          capture_output=True, text=True, check=True)
    reports = json.loads(proc.stdout)
    reports = reports if isinstance(reports, list) else [reports]
    return [r["issues"]["numErrors"] for r in reports]


def luma(path: Path) -> np.ndarray:
    from PIL import Image

    px = np.asarray(Image.open(path).convert("RGB"), np.float64)
    return px @ np.array([0.299, 0.587, 0.114])


def ssim(a: np.ndarray, b: np.ndarray, peak: float = 255.0) -> float:
    """Mean SSIM of two grey images (Gaussian window, sigma 1.5, truncated at 3.5 sigma)."""
    from scipy.ndimage import gaussian_filter

    def blur(x):
        return gaussian_filter(x, 1.5, truncate=3.5)

    c1, c2 = (0.01 * peak) ** 2, (0.03 * peak) ** 2
    mu_a, mu_b = blur(a), blur(b)
    va, vb = blur(a * a) - mu_a**2, blur(b * b) - mu_b**2
    cov = blur(a * b) - mu_a * mu_b
    s = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a**2 + mu_b**2 + c1) * (va + vb + c2))
    return float(s.mean())


def renders(models: dict[str, Path], out: Path, size: int) -> dict[str, dict[str, Path]]:
    """{name: {view: png}} with `texprep render` (pbr), in this process (one GL context)."""
    from texprep.render.camera import Camera
    from texprep.render.job import render_file
    from texprep.render.scene import RenderOptions

    pngs: dict[str, dict[str, Path]] = {}
    for name, model in models.items():
        pngs[name] = {}
        for view in VIEWS:
            png = out / f"{name}_{view}.png"
            render_file(model, png, RenderOptions(size=size, camera=Camera.view(view, 35.0)), overwrite=True)
            pngs[name][view] = png
    return pngs


def bench_one(label: str, src: Path, work: Path, gt: Path, repeat: int, size: int) -> dict:
    texprep = [sys.executable, "-m", "texprep"]
    ours, theirs = work / f"{label}.texprep.glb", work / f"{label}.gltf-transform.glb"
    t_ours = timed([*texprep, "optimize", str(src), "-o", str(ours), "--overwrite"], repeat)
    t_gt = timed([str(gt), "optimize", str(src), str(theirs), "--compress", "meshopt",
                  "--texture-compress", "webp"], repeat)
    errors = validator_errors([ours, theirs])
    pngs = renders({"source": src, "texprep": ours, "gltf-transform": theirs}, work / "renders", size)
    look = {name: {v: ssim(luma(pngs["source"][v]), luma(pngs[name][v])) for v in VIEWS}
            for name in ("texprep", "gltf-transform")}
    in_bytes = src.stat().st_size if src.suffix == ".glb" else sum(
        f.stat().st_size for f in src.parent.rglob("*") if f.is_file())
    return {"input": str(src), "input_bytes": in_bytes,
            "texprep": {"bytes": ours.stat().st_size, "seconds": t_ours, "validator_errors": errors[0],
                        "ssim": look["texprep"]},
            "gltf-transform": {"bytes": theirs.stat().st_size, "seconds": t_gt, "validator_errors": errors[1],
                               "ssim": look["gltf-transform"]}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=os.environ.get("TEXPREP_DATA"), required=not os.environ.get("TEXPREP_DATA"),
                    help="the test data folder (default: $TEXPREP_DATA)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "texprep-bench")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args()
    gt = gltf_transform(args.cache)
    work = Path(tempfile.mkdtemp(prefix="bench-web-"))
    (work / "renders").mkdir()
    pack = upscaled_pack(args.data / "textures" / "denim_fabric", args.cache / "denim_fabric_2k")
    bake = work / "spot_denim2k.glb"
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "texprep", "bake", str(args.data / "models" / "spot" / "spot_triangulated.obj"),
                    "--pack", str(pack), "--subdivide", "2", "--max-texture", "2048", "-o", str(bake)],
                   check=True, capture_output=True)
    print(f"bake input: {bake.stat().st_size / 1e6:.1f} MB in {time.perf_counter() - t:.1f} s")
    inputs = {"bake": bake, "DamagedHelmet": args.data / "gltf-reference" / "DamagedHelmet.glb",
              "metal_tool_chest": args.data / "models" / "polyhaven" / "metal_tool_chest" / "metal_tool_chest_1k.gltf"}
    results = {}
    for label, src in inputs.items():
        r = results[label] = bench_one(label, src, work, gt, args.repeat, args.size)
        a, b = r["texprep"], r["gltf-transform"]
        print(f"{label}: in {r['input_bytes'] / 1e6:.2f} MB | texprep {a['bytes'] / 1e6:.3f} MB {a['seconds']:.2f} s "
              f"err {a['validator_errors']} SSIM {min(a['ssim'].values()):.4f} | gltf-transform {b['bytes'] / 1e6:.3f} MB "
              f"{b['seconds']:.2f} s err {b['validator_errors']} SSIM {min(b['ssim'].values()):.4f} | bytes "
              f"{a['bytes'] / b['bytes']:.2f}x, time {a['seconds'] / b['seconds']:.2f}x")
    load = os.getloadavg()
    print(f"load average {load[0]:.1f} (shared machine)")
    if args.json:
        args.json.write_text(json.dumps({"results": results, "load": load}, indent=2))


if __name__ == "__main__":
    main()
