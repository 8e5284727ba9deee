"""The viewer in headless Chromium + SwiftShader (CPU WebGL2): first frame and orbit rate.

usage: python benchmarks/bench_view.py [--faces 100000] [--frames 60] [--repeat 3]

1. First frame: a prepared (cached) ~100k-triangle model (a procedural torus with the sample
   pack, spherical UVs), pbr at 512²: from page.goto to <html data-ready="true"> (target <= 2 s),
   and the page's own performance.now() at that moment.
2. Orbit: the page's texprepOrbit(N) draws N pbr frames at stepped azimuths, each finished by a
   1-pixel readPixels, at 512² (target >= 20 fps) and 1024²: motion frames (as while dragging:
   half size, no MSAA, scaled up) and full frames (4x MSAA, what a URL state draws); the peer in the same run is
   `texprep render`'s own renderer (moderngl on llvmpipe, in this process) drawing the same glb
   at the same sizes and camera steps (its frame includes the readback of the whole picture).
   Rates are the best of --repeat runs.
Needs Debian's chromium (or TEXPREP_CHROMIUM) and the test extra (playwright). The load average
is printed with the figures: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from view_browser import launch, start_server, stop_server, wait_ready  # noqa: E402


def torus_model(folder: Path, faces: int) -> Path:
    import trimesh

    from texprep.samples.models import torus

    sections = int(round((faces / 4) ** 0.5 * 1.414))
    mesh = torus(sections=sections, rings=max(faces // (2 * sections), 8))
    path = folder / "torus100k.ply"
    trimesh.Trimesh(mesh.positions, mesh.indices, process=False).export(path)
    return path


def poll(url: str, timeout: float = 600) -> dict:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with urllib.request.urlopen(url + "&wait=5") as r:
            doc = json.load(r)
        if doc["state"] in ("ready", "error"):
            return doc
    raise TimeoutError(url)


def headless_fps(glb: Path, size: int, frames: int) -> float:
    from dataclasses import replace

    from texprep.render.camera import Camera
    from texprep.render.env import sky_environment
    from texprep.render.job import load_asset
    from texprep.render.scene import RenderOptions, render

    env = sky_environment()
    with tempfile.TemporaryDirectory() as work:
        asset = load_asset(glb, work)
        opts = RenderOptions(size=size)
        render(asset, env, opts)  # warm-up: the IBL, buffers, programs
        t = time.perf_counter()
        for i in range(frames):
            render(asset, env, replace(opts, camera=Camera(45 + 360 * i / frames, 25)))
        return frames / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--faces", type=int, default=100_000)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=3, help="orbit rates: the best of this many runs")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        model = torus_model(tmp, args.faces)
        proc, url = start_server([model, "--method", "spherical"], tmp / "cache")
        try:
            q = "model=torus100k&pack=tiles&method=spherical"
            t = time.perf_counter()
            doc = poll(f"{url}/api/asset?{q}")
            assert doc["state"] == "ready", doc
            poll(f"{url}/api/env?env=sky")
            print(f"prepare (stage list, buffers, IBL): {time.perf_counter() - t:.2f} s")
            glb = tmp / "cache" / doc["url"].strip("/").split("/", 1)[1] / "asset.glb"
            scene = json.loads((glb.parent / "scene.json").read_text())
            print(f"model: {scene['faces']} triangles")
            with sync_playwright() as pw:
                browser = launch(pw)
                page = browser.new_page(viewport={"width": 1700, "height": 1200})
                page.goto(f"{url}/?{q}&mode=checker&size=64")  # a warm browser: its own start-up is not the page's
                wait_ready(page)
                for size in (512, 1024):
                    page2 = browser.new_page(viewport={"width": 1700, "height": 1200})
                    t = time.perf_counter()
                    page2.goto(f"{url}/?{q}&env=sky&mode=pbr&size={size}")
                    err = wait_ready(page2)
                    first = time.perf_counter() - t
                    assert err is None, err
                    paint, own = page2.evaluate("[window.texprepFirstPaintMs, window.texprepFirstFrameMs]")
                    steps = page2.evaluate("window.texprepTimes")
                    print(f"{size}²: page clock, s: " + ", ".join(f"{k} {v / 1000:.2f}" for k, v in steps.items()))
                    fps = max(page2.evaluate(f"texprepOrbit({args.frames})") for _ in range(args.repeat))
                    full = max(page2.evaluate(f"texprepOrbit({max(args.frames // 4, 3)}, false)") for _ in range(args.repeat))
                    print(f"{size}²: data-ready {first:.2f} s after goto (page clock: first paint {paint / 1000:.2f} s, "
                          f"full frame {own / 1000:.2f} s); orbit {fps:.1f} fps (motion frames), {full:.1f} fps (full frames)")
                    page2.close()
                browser.close()
            for size in (512, 1024):
                print(f"{size}²: peer, texprep render (moderngl/llvmpipe): {headless_fps(glb, size, args.frames // 3):.1f} fps")
        finally:
            stop_server(proc)
    from timing import machine_reference

    print(f"load average: {os.getloadavg()}; machine reference (python -c 'import numpy'): "
          f"{machine_reference():.3f} s (0.090 s on a fast hour)")


if __name__ == "__main__":
    main()
