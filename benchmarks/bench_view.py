"""The viewer in headless Chromium + SwiftShader (CPU WebGL2): first frame and orbit rate.

usage: python benchmarks/bench_view.py [--faces 100000] [--frames 60] [--repeat 3]

1. First frame: a prepared (cached) ~100k-triangle model (a procedural torus with the sample
   pack, spherical UVs), pbr at 512² and 1024², in a fresh page of a warm browser: the page's own
   clock (performance.now(), from navigation start) at each load step, at its first paint (a
   motion-quality frame: target <= 2 s) and at the URL state's full frame; and the wall time from
   page.goto to <html data-ready="true">.
2. Orbit: the page's texprepOrbit(N) draws N pbr frames at stepped azimuths once its screen-space
   figures are in (the server's GL work done): motion frames as while dragging, one an animation
   frame with the adaptive motion scale (target >= 20 fps at 512²), the same at a fixed half
   scale, the same each finished by a 1-pixel readPixels before the next (the previous
   benchmark's loop), and full frames (4x MSAA, every face: what a URL state draws). The peer in
   the same run is `texprep render`'s own renderer (moderngl on llvmpipe, in this process)
   drawing the same glb at the same sizes and camera steps (its frame includes the read-back of
   the whole picture). Rates are the best of --repeat runs.
Needs Debian's chromium (or TEXPREP_CHROMIUM) and the test extra (playwright). The load average
is printed with the figures: the machine is shared. To measure another checkout's page, run this
file with PYTHONPATH set to that checkout (its `texprep view` then serves its own static files).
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
        for az in (0, 180):  # warm-up: the IBL, buffers, programs, and llvmpipe's first frames
            render(asset, env, replace(opts, camera=Camera(az, 25)))
        t = time.perf_counter()
        for i in range(frames):
            render(asset, env, replace(opts, camera=Camera(45 + 360 * i / frames, 25)))
        return frames / (time.perf_counter() - t)


SCREEN = "document.querySelector('#screen').innerText.includes('l2_stretch')"


def wait_screen(page) -> None:
    """The page's screen-space figures are in: the server's GL thread is idle again."""
    page.wait_for_function(SCREEN, timeout=300_000)


def orbit(page, frames: int, repeat: int, moving: bool = True, **opts) -> tuple[float, float | None]:
    """Best rate of ``repeat`` texprepOrbit runs, and the motion scale it ended at (None: a page
    whose texprepOrbit returns a bare rate, i.e. an older checkout: its loop reads back each frame)."""
    best, scale = 0.0, None
    for _ in range(repeat):
        r = page.evaluate(f"texprepOrbit({frames}, {json.dumps(moving)}, {json.dumps(opts)})")
        fps, sc = (r, None) if isinstance(r, (int, float)) else (r["fps"], r["scale"])
        if fps > best:
            best, scale = fps, sc
    return best, scale


def measure_page(browser, url: str, size: int, args) -> None:
    page = browser.new_page(viewport={"width": 1700, "height": 1200})
    t = time.perf_counter()
    page.goto(url)
    err = wait_ready(page)
    first = time.perf_counter() - t
    assert err is None, err
    paint, own = page.evaluate("[window.texprepFirstPaintMs, window.texprepFirstFrameMs]")
    steps = page.evaluate("window.texprepTimes")
    print(f"{size}²: load {os.getloadavg()[0]:.1f}; page clock, s: " + ", ".join(f"{k} {v / 1000:.2f}" for k, v in steps.items()))
    print(f"{size}²: first paint {paint / 1000:.2f} s, full frame {own / 1000:.2f} s (page clock); "
          f"data-ready {first:.2f} s after goto")
    wait_screen(page)
    n = args.frames
    adaptive, scale = orbit(page, n, args.repeat)
    half, _ = orbit(page, n, args.repeat, scale=0.5)
    sync, _ = orbit(page, n, args.repeat, paced=False, scale=0.5)
    full, _ = orbit(page, max(n // 4, 3), args.repeat, moving=False)
    print(f"{size}²: orbit, motion frames: {adaptive:.1f} fps adaptive (scale {scale}), {half:.1f} fps at scale 0.5, "
          f"{sync:.1f} fps at 0.5 read back each frame; full frames {full:.1f} fps; load {os.getloadavg()[0]:.1f}")
    page.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--faces", type=int, default=100_000)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=3, help="orbit rates: the best of this many runs")
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()}")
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
                wait_screen(page)
                page.close()
                for size in (512, 1024):
                    measure_page(browser, f"{url}/?{q}&env=sky&mode=pbr&size={size}", size, args)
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
