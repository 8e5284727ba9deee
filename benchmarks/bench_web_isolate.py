"""The cost of running the web output's native part (meshoptimizer, Pillow's codecs) in a child.

Run: python benchmarks/bench_web_isolate.py [--data DIR (default $TEXPREP_DATA)] [--repeat 3]

On bench_web.py's inputs (the spot bake with a 2K pack, DamagedHelmet, the Poly Haven tool
chest): ``texprep.web.run.optimize_file`` with ``isolate=True`` (a texprep.isolate child started
before the read, the model pickled in and the result out) against ``isolate=False`` (in this
process), alternating, best of --repeat each, in one process. The figure is the ratio and the
difference in seconds. Shared 2-core machine: say the load with the figures.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))


def main() -> None:
    from bench_web import upscaled_pack

    from texprep.web.run import optimize_file

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=os.environ.get("TEXPREP_DATA"), required=not os.environ.get("TEXPREP_DATA"),
                    help="the test data folder (default: $TEXPREP_DATA)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "texprep-bench")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-web-isolate-"))
    pack = upscaled_pack(args.data / "textures" / "denim_fabric", args.cache / "denim_fabric_2k")
    bake = work / "spot_denim2k.glb"
    subprocess.run([sys.executable, "-m", "texprep", "bake", str(args.data / "models" / "spot" / "spot_triangulated.obj"),
                    "--pack", str(pack), "--subdivide", "2", "--max-texture", "2048", "-o", str(bake)],
                   check=True, capture_output=True)
    inputs = {"bake": bake, "DamagedHelmet": args.data / "gltf-reference" / "DamagedHelmet.glb",
              "metal_tool_chest": args.data / "models" / "polyhaven" / "metal_tool_chest" / "metal_tool_chest_1k.gltf"}
    for label, src in inputs.items():
        best = {True: float("inf"), False: float("inf")}
        sizes = {}
        for _ in range(args.repeat):
            for isolate in (True, False):
                out = work / f"{label}.{isolate}.glb"
                t = time.perf_counter()
                optimize_file(src, out, overwrite=True, isolate=isolate)
                best[isolate] = min(best[isolate], time.perf_counter() - t)
                sizes[isolate] = out.read_bytes()
        same = sizes[True] == sizes[False]
        print(f"{label}: isolated {best[True]:.2f} s, in process {best[False]:.2f} s, "
              f"ratio {best[True] / best[False]:.3f}, +{best[True] - best[False]:.2f} s; same bytes: {same}")
    print(f"load average {os.getloadavg()[0]:.1f} (shared machine)")


if __name__ == "__main__":
    main()
