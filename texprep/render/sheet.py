"""Labelled contact sheets: one grid per model and mode, methods as rows, views as columns.

A cell that failed to render is drawn as a dark tile with a red cross and the error's first
words, so one bad method never loses the sheet.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

LABEL = 18  # pixels of the label strips


def contact_sheet(cells: Mapping[tuple[str, str], np.ndarray | str], rows: Sequence[str], cols: Sequence[str],
                  tile: int, title: str = "") -> np.ndarray:
    """``cells[(row, col)]`` is a (tile, tile, 3) picture or an error message."""
    from PIL import Image, ImageDraw

    left = max(LABEL * 5, 90)
    w, h = left + tile * len(cols), LABEL * 2 + tile * len(rows)
    pic = Image.new("RGB", (w, h), (32, 32, 36))
    draw = ImageDraw.Draw(pic)
    draw.text((4, 3), title, fill=(235, 235, 235))
    for j, c in enumerate(cols):
        draw.text((left + j * tile + 4, LABEL + 3), c, fill=(220, 220, 220))
    for i, r in enumerate(rows):
        y = LABEL * 2 + i * tile
        draw.text((4, y + tile // 2 - 6), r, fill=(220, 220, 220))
        for j, c in enumerate(cols):
            x = left + j * tile
            cell = cells.get((r, c), "not rendered")
            if isinstance(cell, str):
                draw.rectangle([x, y, x + tile - 1, y + tile - 1], fill=(60, 20, 20))
                a, b = 3, tile - 4  # inset: a wide line's caps must stay inside the cell
                draw.line([x + a, y + a, x + b, y + b], fill=(230, 40, 40), width=3)
                draw.line([x + a, y + b, x + b, y + a], fill=(230, 40, 40), width=3)
                draw.text((x + 4, y + 4), "FAILED", fill=(255, 255, 255))
                draw.text((x + 4, y + 18), cell[: max(tile // 7, 8)], fill=(255, 200, 200))
            else:
                pic.paste(Image.fromarray(np.asarray(cell)).resize((tile, tile)), (x, y))
    return np.asarray(pic)


def demo_environment():
    """The first shared env map when TEXPREP_DATA is set, else the generated sky."""
    from texprep.render.env import load_environment, sky_environment

    data = os.environ.get("TEXPREP_DATA")
    if data:
        maps = sorted((Path(data) / "envmaps").glob("*.hdr"))
        if maps:
            return load_environment(maps[0])
    return sky_environment()


def render_sheets(glbs: Mapping[tuple[str, str], Path | str], folder: Path, *, modes=("pbr", "checker"),
                  views=("three-quarter", "front"), tile: int = 192, env=None, cache_dir=None,
                  progress=None) -> dict[str, str]:
    """One sheet per model and mode of the (model, method) -> .glb files; returns name -> path."""
    import tempfile

    from texprep.render.camera import Camera
    from texprep.render.job import load_asset, write_png
    from texprep.render.scene import RenderOptions, render

    env = env or demo_environment()
    models = list(dict.fromkeys(m for m, _ in glbs))
    methods = list(dict.fromkeys(k for _, k in glbs))
    written = {}
    with tempfile.TemporaryDirectory(prefix="texprep-sheets-") as work:
        assets = {}
        for key, path in glbs.items():
            try:
                assets[key] = load_asset(path, Path(work) / f"{key[0]}-{key[1]}")
            except Exception as exc:  # a failed cell is marked on the sheet
                assets[key] = str(exc)
        for model in models:
            for mode in modes:
                if progress:
                    progress(f"rendering {model} ({mode})")
                cells: dict[tuple[str, str], np.ndarray | str] = {}
                for method in methods:
                    asset = assets.get((model, method), "no model")
                    for view in views:
                        if isinstance(asset, str):
                            cells[(method, view)] = asset
                            continue
                        try:
                            opts = RenderOptions(mode=mode, size=tile, camera=Camera.view(view))
                            cells[(method, view)] = render(asset, env, opts, cache_dir=cache_dir).image
                        except Exception as exc:
                            cells[(method, view)] = str(exc)
                name = f"{model}_{mode}.png"
                write_png(folder / name, contact_sheet(cells, methods, views, tile, f"{model} - {mode}"))
                written[name] = str(folder / name)
    return written
