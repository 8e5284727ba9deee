"""Headless Chromium (Debian's, through SwiftShader) driven by Playwright, for the viewer's tests
and benchmarks/bench_view.py; and a `texprep view` server in a child process."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

CHROMIUM = os.environ.get("TEXPREP_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
READY = "document.documentElement.dataset.ready === 'true' || !!document.documentElement.dataset.error"


def launch(playwright):
    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"no Chromium at {CHROMIUM}: apt-get install -y chromium (or set TEXPREP_CHROMIUM)")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=ARGS)


def start_server(args: list[str], cache: Path) -> tuple[subprocess.Popen, str]:
    env = dict(os.environ, TEXPREP_VIEW_CACHE=str(cache))
    proc = subprocess.Popen([sys.executable, "-m", "texprep", "view", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    line = proc.stdout.readline()
    if not line.startswith("view: "):
        proc.kill()
        raise RuntimeError(f"texprep view did not start: {line}{proc.stderr.read()}")
    return proc, line.split()[1].rstrip("/")


def stop_server(proc: subprocess.Popen) -> int:
    proc.terminate()
    try:
        return proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def wait_ready(page, timeout_ms: float = 120_000) -> str | None:
    """Wait for the frame of the page's URL state; returns data-error (None when drawn)."""
    page.wait_for_function(READY, timeout=timeout_ms)
    return page.evaluate("document.documentElement.dataset.error || null")


def canvas_shot(page, canvas: str = "#view") -> np.ndarray:
    """A screenshot of the page clipped to the canvas, (H, W, 3) uint8."""
    from PIL import Image

    box = page.locator(canvas).bounding_box()
    w, h = page.evaluate(f"[document.querySelector('{canvas}').width, document.querySelector('{canvas}').height]")
    png = page.screenshot(clip={"x": round(box["x"]), "y": round(box["y"]), "width": w, "height": h})
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
