"""The model x method grid: load, unwrap, measure, catch per-cell failures; then write DIR.

``run_report`` runs model files as a batch (texprep.report.batch: run_batch, then the step
``report.write``, which builds the report with ``report_from_cells``). ``build_report`` measures
in-memory meshes (``texprep.select.measure_method``, the cell best_projection and uv.auto
measure) and returns the report dict (schema.json) plus the UV geometry of each cell for the
figures; ``write_report`` writes report.json/.md/.html and images/.
Wall-clock times and the build time go to timings.json, apart from the results, so the same
inputs give byte-identical report files.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.geometry.unwrap import METHODS, canonical_method
from texprep.plain import plain
from texprep.report.best import OVERLAP_RULES, best_per_column, overlap_rule, recommend
from texprep.select import AS_IS, Measured, error_text, measure_method
from texprep.types import Mesh
from texprep.uv_options import uv_options

SCHEMA_VERSION = 1
Progress = Callable[[int, int, str], None]  # (done, total, what is being done now)


@dataclass
class ReportRun:
    """A built report: the JSON-ready dict and, per (model id, method), what was measured."""

    report: dict[str, Any]
    cells: dict[tuple[str, str], Measured] = field(default_factory=dict)
    timings: dict[str, Any] = field(default_factory=dict)  # timings.json: kept out of the results


def parse_methods(methods: str | Sequence[str] | None) -> tuple[str, ...] | None:
    """A comma list or sequence of method names, validated and de-duplicated; None = default."""
    if methods is None:
        return None
    items = methods.split(",") if isinstance(methods, str) else list(methods)
    names = tuple(dict.fromkeys(canonical_method(m) for m in items if m.strip()))
    if not names:
        raise InputError("methods is empty; give a comma list such as spherical,xatlas")
    return names



def _slug(name: str, taken: set[str]) -> str:
    base = re.sub(r"[^a-z0-9_-]+", "-", name.lower()).strip("-") or "model"
    slug, n = base, 2
    while slug in taken:
        slug, n = f"{base}-{n}", n + 1
    taken.add(slug)
    return slug


def _load(model: str | Path | Mesh) -> tuple[str, str | None, Mesh]:
    if isinstance(model, Mesh):
        return model.name, None, model
    from texprep.geometry.io import load_mesh

    path = Path(model)
    return path.stem, str(path), load_mesh(path)


def build_report(
    models: Sequence[str | Path | Mesh],
    methods: str | Sequence[str] | None = None,
    *,
    tile_size: float = 1.0,
    pack: dict[str, Any] | None = None,
    progress: Progress | None = None,
    keep_geometry: bool = True,
    texel_aspect: float = 1.0,
    ctx: RunContext | None = None,
) -> ReportRun:
    """Measure every model with every method; a failing cell becomes that cell's error.

    ``methods`` None means all of METHODS plus "as-is" for models that have UVs. Raises
    InputError if no cell at all could be measured. ``ctx``: run settings (xatlas isolation,
    timeout) of every cell.
    """
    wanted = parse_methods(methods)
    if not (np.isfinite(tile_size) and tile_size > 0):
        raise InputError(f"tile_size must be a positive number, got {tile_size}")
    if not models:
        raise InputError("no models given")
    say = progress or (lambda _d, _t, _w: None)
    started, t0 = datetime.now(UTC).isoformat(timespec="seconds"), time.perf_counter()
    taken: set[str] = set()
    loaded = []
    for model in models:
        label = model.name if isinstance(model, Mesh) else Path(model).name
        say(0, 0, f"loading {label}")  # total 0: not known until every model is loaded
        try:
            name, path, mesh = _load(model)
            err = None
        except Exception as exc:  # an unreadable model still gets its row, with the error
            name, path, mesh, err = Path(str(model)).stem, str(model), None, error_text(exc)
        has_uvs = mesh is not None and mesh.uvs is not None
        cols = wanted or ((*METHODS, AS_IS) if has_uvs else METHODS)
        loaded.append((_slug(name, taken), name, path, mesh, err, cols))

    run = ReportRun(report={})
    total = sum(len(cols) for *_, cols in loaded)
    done, rows = 0, []
    seconds: dict[str, dict[str, float]] = {}
    for model_id, name, path, mesh, err, cols in loaded:
        cells, ok = [], {}
        for method in cols:
            say(done, total, f"{name} / {method}")
            t_cell = time.perf_counter()
            cell, measured = _cell(mesh, method, err, tile_size, texel_aspect, ctx)
            seconds.setdefault(model_id, {})[method] = round(time.perf_counter() - t_cell, 3)
            cells.append(cell)
            if measured is not None:
                ok[method] = cell["metrics"]
                if keep_geometry:
                    run.cells[(model_id, method)] = measured
            done += 1
        rows.append(_model_row(model_id, name, path, mesh, err, cells, ok, cols, overlap_rule(pack)))
    say(done, total, "done")

    n_ok = sum(c["status"] == "ok" for r in rows for c in r["cells"])
    if n_ok == 0:
        first = next((c["error"] for r in rows for c in r["cells"] if c["error"]), "no cells")
        raise InputError(f"nothing could be measured: every model x method failed (first: {first})")
    all_methods = list(dict.fromkeys(m for *_, cols in loaded for m in cols))
    from texprep import __version__

    run.report = {
        "schema_version": SCHEMA_VERSION,
        "generator": {"name": "texprep", "version": __version__},
        "options": {"methods": list(wanted) if wanted else None, "tile_size": float(tile_size), "texel_aspect": float(texel_aspect), "pack": pack},
        "methods": all_methods,
        "overlap_rule": {"rule": overlap_rule(pack), "text": OVERLAP_RULES[overlap_rule(pack)]},
        "models": rows,
        "summary": {
            "models": len(rows),
            "cells": total,
            "ok": n_ok,
            "failed": total - n_ok,
            "recommendations": {r["id"]: r["recommendation"]["method"] for r in rows},
        },
        "images": {},
    }
    run.timings = {"created": started, "total_s": round(time.perf_counter() - t0, 3), "cells": seconds}
    return run


def _cell(mesh: Mesh | None, method: str, load_error: str | None, tile_size: float, texel_aspect: float = 1.0,
          ctx: RunContext | None = None):
    """One model x method cell: select.measure_method (the stages uv.METHOD -> metrics)."""
    cell: dict[str, Any] = {"method": method, "status": "error", "metrics": None, "error": None, "images": {}}
    measured = None
    if mesh is None:
        cell["error"] = f"model could not be loaded: {load_error}"
        return cell, None
    try:
        base = None if method == AS_IS else uv_options(method, tile_size=tile_size, texel_aspect=texel_aspect)
        measured = measure_method(mesh, method, base, ctx)
        cell.update(status="ok", metrics=plain(measured.metrics))
    except Exception as exc:  # an xatlas crash or a degenerate model fails this cell only
        cell["error"] = error_text(exc)
        cell["error_type"] = type(exc).__name__
    return cell, measured


def _model_row(model_id, name, path, mesh, err, cells, ok, cols, rule="unique") -> dict[str, Any]:
    return {
        "id": model_id,
        "name": name,
        "path": path,
        "faces": None if mesh is None else mesh.n_faces,
        "vertices": None if mesh is None else mesh.n_vertices,
        "has_uvs": mesh is not None and mesh.uvs is not None,
        "error": err,
        "cells": cells,
        "best": best_per_column(ok, rule),
        "recommendation": recommend(ok, list(cols), rule),
        "overlap_rule": rule,
    }


@dataclass(frozen=True)
class CellResult:
    """One model x method cell measured elsewhere (a batch cell): its metrics or its error,
    the UV geometry the figures draw (None: no figures for it) and its seconds (timings.json)."""

    method: str
    metrics: dict[str, Any] | None = None
    error: str | None = None
    measured: Measured | None = None
    error_type: str | None = None  # the exception's class (NativeCrash, InputError, ...)
    seconds: float | None = None


def report_from_cells(
    models: Sequence[tuple[str, str | None, dict[str, Any], Sequence[CellResult]]],
    methods: Sequence[str] | None, *, tile_size: float, pack: dict[str, Any] | None = None,
    texel_aspect: float = 1.0,
) -> ReportRun:
    """The report of cells a batch measured (``report.write``, and so ``texprep report``):
    ``models`` = (name, path, {faces, vertices, has_uvs, error}, cells) each, ``error``: why the
    model could not be loaded; the same rows, ranking and recommendation as build_report."""
    from texprep import __version__

    # a pack that says whether it tiles (texprep report --pack) picks the rule; else "unique"
    rule = overlap_rule(pack) if pack and "tiles" in pack else "unique"
    run, rows, taken = ReportRun(report={}), [], set()
    seconds: dict[str, dict[str, float]] = {}
    for name, path, info, cells in models:
        model_id = _slug(name, taken)
        out_cells, ok = [], {}
        for c in cells:
            cell: dict[str, Any] = {"method": c.method, "status": "ok" if c.metrics is not None else "error",
                                    "metrics": None if c.metrics is None else plain(c.metrics),
                                    "error": None if c.metrics is not None else (c.error or "not run"), "images": {}}
            if c.metrics is None and c.error_type:
                cell["error_type"] = c.error_type
            out_cells.append(cell)
            if c.seconds is not None:
                seconds.setdefault(model_id, {})[c.method] = round(c.seconds, 3)
            if c.metrics is not None:
                ok[c.method] = cell["metrics"]
                if c.measured is not None:
                    run.cells[(model_id, c.method)] = c.measured
        cols = [c.method for c in cells]
        rows.append({"id": model_id, "name": name, "path": path, "faces": info.get("faces"),
                     "vertices": info.get("vertices"), "has_uvs": bool(info.get("has_uvs")),
                     "error": info.get("error"), "cells": out_cells, "best": best_per_column(ok, rule),
                     "recommendation": recommend(ok, cols, rule), "overlap_rule": rule})
    total = sum(len(r["cells"]) for r in rows)
    n_ok = sum(c["status"] == "ok" for r in rows for c in r["cells"])
    run.report = {
        "schema_version": SCHEMA_VERSION,
        "generator": {"name": "texprep", "version": __version__},
        "options": {"methods": None if methods is None else list(methods), "tile_size": float(tile_size),
                    "texel_aspect": float(texel_aspect), "pack": pack},
        "methods": list(dict.fromkeys(m for r in rows for m in (c["method"] for c in r["cells"]))),
        "overlap_rule": {"rule": rule, "text": OVERLAP_RULES[rule]},
        "models": rows,
        "summary": {"models": len(rows), "cells": total, "ok": n_ok, "failed": total - n_ok,
                    "recommendations": {r["id"]: r["recommendation"]["method"] for r in rows}},
        "images": {},
    }
    # the cells' own seconds (they ran as a batch; its wall time is in its run.json)
    run.timings = {"created": datetime.now(UTC).isoformat(timespec="seconds"),
                   "total_s": round(sum(v for cols in seconds.values() for v in cols.values()), 3), "cells": seconds}
    return run


def check_report_dir(out: Path, *, overwrite: bool = False, inputs: Sequence[str | Path] = ()) -> None:
    """Refuse a file, an unwritable place, or a folder holding anything no texprep report wrote
    (the report folder is replaced whole; see docs/safety.md)."""
    from texprep.ownership import check_output_dir

    check_output_dir(out, "report", inputs=inputs, overwrite=overwrite)


def write_report(
    run: ReportRun, out_dir: str | Path, *, figures: bool = True, progress: Progress | None = None,
    overwrite: bool = False, renders: bool = False, env: str | Path | None = None, render_size: int = 384,
    material: Any = None,
) -> dict[str, Path]:
    """Build report.json/.md/.html and images/ in a staging folder, then swap it in whole.

    ``renders``: a pbr and a checker picture per cell and its screen-space metrics
    (texprep.report.renders; ``env`` None = the generated sky)."""
    from texprep.atomic import atomic_dir
    from texprep.ownership import write_record
    from texprep.report.html import render_html
    from texprep.report.markdown import render_markdown

    out = Path(out_dir)
    check_report_dir(out, overwrite=overwrite)
    report = run.report
    images: dict[str, bytes] = {}
    if figures:
        import os

        from texprep.report.figures import draw_all

        images = draw_all(run, progress=progress, workers=os.cpu_count() or 1)
    if renders:
        from texprep.report.renders import draw_renders

        images.update(draw_renders(run, env=env, size=render_size, progress=progress, material=material))
    names = {"json": "report.json", "md": "report.md", "html": "report.html", "timings": "timings.json"}
    with atomic_dir(out, verify=lambda: check_report_dir(out, overwrite=overwrite)) as tmp:
        if images:
            (tmp / "images").mkdir()
        for rel, data in images.items():
            (tmp / "images" / Path(rel).name).write_bytes(data)
        (tmp / names["json"]).write_text(json.dumps(report, indent=2) + "\n", "utf-8")
        (tmp / names["md"]).write_text(render_markdown(report), "utf-8")
        (tmp / names["html"]).write_text(render_html(report, images), "utf-8")
        (tmp / names["timings"]).write_text(json.dumps(run.timings, indent=2) + "\n", "utf-8")
        write_record(tmp, "report")  # proves the folder ours to the next run
    return {k: out / v for k, v in names.items()}


def run_report(
    models: Sequence[str | Path | Mesh],
    out_dir: str | Path,
    methods: str | Sequence[str] | None = None,
    *,
    pack: str | Path | None = None,
    tile_size: float | None = None,
    figures: bool = True,
    progress: Progress | None = None,
    overwrite: bool = False,
    ctx: RunContext | None = None,
    renders: bool = False,
    env: str | Path | None = None,
) -> dict[str, Any]:
    """Build and write the report for ``models`` into ``out_dir``; returns the report dict.

    Model files are a batch (``report_plan``: the cells of pipelines/report.toml, then the
    batch-level step ``report.write``) run by texprep.batch.run_batch in a work folder; the
    report folder it writes is then put at ``out_dir`` whole. In-memory meshes have no file for
    a cell to load: they are measured here by the same cell (build_report).

    ``renders``: pbr and checker pictures per cell under ``env`` (None: the generated sky)
    and the screen-space metrics; skipped with a note in report["renders"] without EGL.
    ``pack`` (raw or ingested) is only read for its name and tile size; an explicit
    ``tile_size`` wins over the pack's.
    """
    wanted = parse_methods(methods)  # fail on a bad list before loading anything
    for m in models:
        if not isinstance(m, Mesh) and not Path(m).is_file():
            raise InputError("not a file" if Path(m).exists() else "model file not found", m)
    if not models:
        raise InputError("no models given")
    if tile_size is not None and not (np.isfinite(tile_size) and tile_size > 0):
        raise InputError(f"tile_size must be a positive number, got {tile_size}")
    check_report_dir(Path(out_dir), overwrite=overwrite, inputs=[*(m for m in models if not isinstance(m, Mesh)), *([pack] if pack else []), *([env] if env else [])])
    environ = None
    if renders and env is not None:
        from texprep.render.env import load_environment

        environ = load_environment(env)  # a missing or corrupt env fails before anything is measured
    if figures:
        from texprep.errors import require

        require("matplotlib", "report")
    from texprep.report.batch import pack_info as read_pack

    pack_info = read_pack(pack) if pack is not None else None
    size = tile_size if tile_size is not None else (pack_info or {}).get("tile_size_m") or 1.0
    aspect = (pack_info or {}).get("texel_aspect") or 1.0
    if any(isinstance(m, Mesh) for m in models):
        run = build_report(models, methods, tile_size=float(size), pack=pack_info, progress=progress,
                           texel_aspect=aspect, ctx=ctx)
        paths = write_report(run, out_dir, figures=figures, progress=progress, overwrite=overwrite, renders=renders,
                             env=environ)
        run.report["files"] = {k: str(v) for k, v in paths.items()}
        run.report["timings"] = run.timings
        return run.report
    from texprep.report.batch import remembered_pack, run_batch_report

    with remembered_pack(pack, pack_info):  # report.write records the entry without reading the pack again
        return run_batch_report([Path(m) for m in models], Path(out_dir), wanted, tile_size=float(size),
                                texel_aspect=float(aspect), pack=None if pack is None else Path(pack),
                                figures=figures, renders=renders, env=None if env is None else Path(env),
                                progress=progress, overwrite=overwrite, ctx=ctx)
