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
PNG_LEVEL = 1  # zlib level of written PNGs: much faster to encode than Pillow's 6, a little larger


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


def _render_stage(cell):
    return next((s for s in cell.stages if s.name == "render" and getattr(s.options, "sheets", None)), None)


def wants_sheets(plan) -> bool:
    """Does any cell's render stage ask for batch contact sheets (its ``sheets`` option)?"""
    return any(_render_stage(c) is not None for c in plan.cells)


def batch_sheets(plan, records: Sequence[Mapping], ctx, *, overwrite: bool = False) -> dict[str, str]:
    """After a batch: per model and mode one contact sheet of the cells' frames (rows: the
    cell's other matrix values, e.g. the method; columns: views), into the render stage's
    ``sheets`` folder, replaced whole (texprep.atomic, texprep.ownership). A failed cell, or
    a frame that is missing, is a marked cell with its error. Returns sheet name -> path."""
    from PIL import Image

    from texprep.atomic import atomic_dir
    from texprep.ownership import check_output_dir, write_record

    by_id = {r.get("id"): r for r in records}
    keys = {k for c in plan.cells for k in c.values}
    varying = [k for k in keys if k != "model" and len({c.values.get(k) for c in plan.cells}) > 1]
    groups: dict[tuple[str, str], dict] = {}  # (folder, model) -> rows, views, modes, cells, tile
    for cell in plan.cells:
        stage = _render_stage(cell)
        if stage is None:
            continue
        o = stage.options
        model = str(cell.values.get("model", plan.name))
        row = " ".join(str(v) for k, v in cell.values.items() if k in varying) or cell.id
        g = groups.setdefault((o.sheets, model), {"rows": [], "views": [], "modes": [], "cells": {}, "tile": o.size})
        g["rows"].append(row)
        g["views"] += [v for v in o.views if v not in g["views"]]
        g["modes"] += [m for m in o.modes if m not in g["modes"]]
        rec = by_id.get(cell.id) or {}
        cctx = ctx.with_values(**cell.values)
        for mode in o.modes:
            for view in o.views:
                if rec.get("status") not in ("ok", "skipped"):
                    g["cells"][(mode, row, view)] = str(rec.get("error") or rec.get("status") or "not run")
                    continue
                path = cctx.output_path(o.file, view=view, mode=mode)
                try:
                    with Image.open(path) as im:
                        g["cells"][(mode, row, view)] = np.asarray(im.convert("RGB"))
                except OSError as exc:
                    g["cells"][(mode, row, view)] = f"frame unreadable: {exc.strerror or exc}"
    written: dict[str, str] = {}
    for folder in dict.fromkeys(f for f, _ in groups):
        target = Path(plan.out_dir) / folder
        check_output_dir(target, "sheets", overwrite=overwrite)
        with atomic_dir(target, verify=lambda t=target: check_output_dir(t, "sheets", overwrite=overwrite)) as tmp:
            for (f, model), g in groups.items():
                if f != folder:
                    continue
                for mode in g["modes"]:
                    cells = {(r, v): pic for (m, r, v), pic in g["cells"].items() if m == mode}
                    name = f"{model}_{mode}.png"
                    sheet = contact_sheet(cells, g["rows"], g["views"], g["tile"], f"{model} - {mode}")
                    Image.fromarray(sheet).save(tmp / name, format="PNG", compress_level=PNG_LEVEL)
                    written[f"{folder}/{name}"] = str(target / name)
            write_record(tmp, "sheets")  # proves the folder ours to the next run
    return written
