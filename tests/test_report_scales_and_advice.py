"""The report's figures and advice: shared colour scales, defects are never "best", overlap measured
and shown, box layouts readable, no colliding titles or colour bars (all on real models)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from texprep.metrics.overlap import coverage, uv_overlap
from texprep.report.best import COLUMNS, OVERLAP_LIMIT, best_per_column, defects, recommend
from texprep.report.figures import (
    bar_figure,
    draw_model,
    face_fields,
    field_scale,
    shared_scales,
    uv_figure,
    view3d_figure,
)
from texprep.report.html import render_html
from texprep.report.markdown import render_markdown
from texprep.report.run import build_report

FAST = "spherical,cylindrical,box"  # no xatlas: these tests stay quick
COLUMN_INDEX = {path: i for i, (path, _label, _better) in enumerate(COLUMNS)}


def _grid(n: int, flip_every: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid of unit squares, each cut along alternating diagonals (optionally CW)."""
    uv = np.stack(np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="xy"), -1).reshape(-1, 2) / n
    faces = []
    for j, i in itertools.product(range(n), range(n)):
        a = j * (n + 1) + i
        b, c, d = a + 1, a + n + 1, a + n + 2
        faces += [[a, b, d], [a, d, c]] if (i + j) % 2 else [[a, b, c], [b, d, c]]
    idx = np.array(faces)
    if flip_every:
        idx[::flip_every] = idx[::flip_every, ::-1]
    return uv.astype(np.float64), idx


@pytest.fixture(scope="module")
def sphere_run(data_dir):
    return build_report([data_dir / "models" / "sphere.ply"], FAST)


@pytest.fixture(scope="module")
def suzanne_run(data_dir):
    return build_report([data_dir / "models" / "suzanne.obj"], "spherical,box")


# --- UV overlap -------------------------------------------------------------------------


@pytest.mark.parametrize(("n", "res"), [(6, 37), (6, 48), (6, 512), (4, 6), (4, 14)])
def test_a_tiling_of_triangles_has_no_overlap_whatever_the_winding_or_resolution(n, res):
    # (4, 6) and (4, 14): grid lines and diagonals run exactly through pixel centres (ties)
    uv, idx = _grid(n, flip_every=3)
    cov = coverage(uv, idx, res)
    assert cov.min() == 1 and cov.max() == 1  # shared edges and vertices counted exactly once
    assert uv_overlap(uv, idx, res) == 0.0


def test_overlap_is_the_area_covered_twice_over_the_area_covered():
    uv, idx = _grid(2)
    shifted = uv + [0.5, 0.0]  # a copy moved half a width: union 1.5, covered twice 0.5
    both = np.vstack([uv, shifted])
    faces = np.vstack([idx, idx + len(uv)])
    assert uv_overlap(both, faces, 1024) == pytest.approx(1 / 3, abs=0.005)
    assert uv_overlap(uv, idx[:0]) is None


def test_box_on_a_sphere_overlaps_completely_and_the_spherical_map_does_not(sphere_run):
    cells = {c["method"]: c["metrics"] for c in sphere_run.report["models"][0]["cells"]}
    assert cells["box"]["uv_overlap"] > 0.9  # opposite sides land on the same square
    assert cells["spherical"]["uv_overlap"] < OVERLAP_LIMIT
    assert defects(cells["box"])["uv_overlap"].startswith("overlap")


# --- best shading and the recommendation ---------------------------------------------------


def _rows(data_dir, tile_size):
    models = [data_dir / "models" / "spot" / "spot_triangulated.obj", data_dir / "models" / "sphere.ply"]
    return build_report(models, FAST, tile_size=tile_size, keep_geometry=False).report["models"]


@pytest.mark.parametrize("tile_size", [2.0, 8.0])
def test_packing_charts_and_seams_are_best_only_among_clean_layouts(data_dir, tile_size):
    saw_overpacked = False
    for row in _rows(data_dir, tile_size):
        ok = {c["method"]: c["metrics"] for c in row["cells"] if c["status"] == "ok"}
        for path in ("packing_efficiency", "charts", "seam_length_normalized"):
            for method in row["best"][path]:
                m = ok[method]
                assert m["flipped_faces"] == 0 and m["uv_overlap"] <= OVERLAP_LIMIT, (row["id"], path, method)
                assert path != "packing_efficiency" or m["packing_efficiency"] <= 1.0
        packing = {k: m["packing_efficiency"] for k, m in ok.items() if m["packing_efficiency"] is not None}
        saw_overpacked |= any(v > 1 for v in packing.values())
        md_lines = render_markdown(_report_stub(row)).splitlines()
        html = render_html(_report_stub(row), {})
        for method, m in ok.items():
            line = next(ln for ln in md_lines if ln.startswith(f"| {method} |"))
            overlap_cell = line.split(" | ")[COLUMN_INDEX["uv_overlap"] + 1]
            assert ("\u26a0" in overlap_cell) == (m["uv_overlap"] > OVERLAP_LIMIT), (method, overlap_cell)
            html_row = [r for r in html.split("<tr") if r.split("</td>", 1)[0].endswith(f"<td>{method}")][-1]  # the model table
            assert ('class="warn"' in html_row) == bool(defects(m)), method
    if tile_size == 2.0:
        assert saw_overpacked  # spot's box layout packs to more than 1: overlapping charts


def _report_stub(row):
    return {
        "schema_version": 1,
        "generator": {"version": "test"},
        "created": "now",
        "options": {"tile_size": 1.0, "pack": None},
        "summary": {"ok": 1, "cells": 1, "failed": 0},
        "models": [row],
        "images": {},
    }


def test_spot_box_packing_above_one_is_a_warning_not_the_best(data_dir):
    row = next(r for r in _rows(data_dir, 2.0) if r["id"] == "spot_triangulated")
    box = next(c for c in row["cells"] if c["method"] == "box")["metrics"]
    assert box["packing_efficiency"] > 1 and "box" not in row["best"]["packing_efficiency"]
    line = next(ln for ln in render_markdown(_report_stub(row)).splitlines() if ln.startswith("| box |"))
    assert "\u26a0" in line and "overlapping charts" in line and f"{box['uv_overlap']:.0%}" in line
    # the one-chart projections fold over (flips and overlap), so they are not the best cut either
    assert not {"spherical", "cylindrical"} & set(row["best"]["charts"])


def test_a_plain_max_or_min_would_have_rewarded_the_defects(data_dir):
    row = next(r for r in _rows(data_dir, 2.0) if r["id"] == "spot_triangulated")
    ok = {c["method"]: c["metrics"] for c in row["cells"]}
    packing = {m: v["packing_efficiency"] for m, v in ok.items() if v["packing_efficiency"] is not None}
    assert max(packing, key=packing.get) == "box" and row["best"]["packing_efficiency"] == []
    fewest = min(v["charts"] for v in ok.values())
    naive = {m for m, v in ok.items() if v["charts"] == fewest}
    assert naive <= {"spherical", "cylindrical"} and all(ok[m]["flipped_faces"] > 0 for m in naive)
    assert best_per_column(ok)["charts"] == row["best"]["charts"] and not naive & set(row["best"]["charts"])


def test_recommendation_penalises_overlap_on_a_real_sphere(sphere_run):
    row = sphere_run.report["models"][0]
    ok = {c["method"]: c["metrics"] for c in row["cells"]}
    assert ok["box"]["l2_stretch"] < ok["spherical"]["l2_stretch"]  # box stretches least ...
    assert row["recommendation"]["method"] == "spherical"  # ... but every texel is used twice
    rec = recommend({"box": ok["box"]}, ["box"])
    assert "UV overlap" in rec["reason"] and rec["score"] > 5 * ok["box"]["l2_stretch"]


# --- shared colour scales --------------------------------------------------------------------


def test_every_method_of_a_model_is_drawn_on_the_same_scale(suzanne_run):
    row = suzanne_run.report["models"][0]
    _images, drawn = draw_model(row, suzanne_run)
    assert set(drawn) == {"spherical", "box"}
    for view in ("uv", "view3d"):
        limits = [drawn[m][view] for m in drawn]
        assert all(lim == limits[0] for lim in limits), view  # read back from the drawn artists
    for key, (lo, hi, kind) in drawn["box"]["uv"].items():  # the report records the scale it drew
        assert row["scales"][key] == {"min": pytest.approx(lo), "max": pytest.approx(hi), "scale": kind}
    # ... and sharing matters: drawn on its own, box would get a much narrower stretch range
    measured = suzanne_run.cells[("suzanne", "box")]
    own = field_scale(face_fields(measured.positions, measured.indices, measured.uv)["stretch"], False)
    assert drawn["box"]["uv"]["stretch"][1] > 2 * own.vmax


def test_shared_scales_give_pixel_identical_colour_bars(suzanne_run):
    """Pixel check: each method's colour bars, cut out of the rendered figure, are the same."""

    def bar_pixels(method, scales):
        m = suzanne_run.cells[("suzanne", method)]
        fields = face_fields(m.positions, m.indices, m.uv, m.position_ids)
        fig, info, _note = view3d_figure(m.positions, m.indices, fields, "same title", scales)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        crops = []
        for cb in info["colorbars"]:
            b = cb.ax.get_tightbbox(fig.canvas.get_renderer())
            crops.append(rgba[int(rgba.shape[0] - b.y1) : int(rgba.shape[0] - b.y0), int(b.x0) : int(b.x1)].copy())
        return fields, crops

    row = suzanne_run.report["models"][0]
    draw_model(row, suzanne_run)
    from texprep.report.figures import Scale

    shared = {k: Scale(v["min"], v["max"], v["scale"] == "log") for k, v in row["scales"].items()}
    box_fields, box_bars = bar_pixels("box", shared)
    _f, sph_bars = bar_pixels("spherical", shared)
    for a, b in zip(box_bars, sph_bars, strict=True):
        assert a.shape == b.shape and np.array_equal(a, b)
    _f, own_bars = bar_pixels("box", shared_scales([box_fields]))  # per-plot scales: bars differ
    assert not all(a.shape == b.shape and np.array_equal(a, b) for a, b in zip(box_bars, own_bars, strict=True))


# --- box layouts, collisions ----------------------------------------------------------------


def _drawn_triangles(fig) -> np.ndarray:
    from matplotlib.collections import PolyCollection

    coll = next(c for c in fig.axes[0].collections if isinstance(c, PolyCollection))
    return np.array([p.vertices[:3] for p in coll.get_paths()])


def test_box_charts_are_spread_apart_so_none_covers_another(sphere_run):
    row = sphere_run.report["models"][0]
    for method, metrics in ((c["method"], c["metrics"]) for c in row["cells"]):
        m = sphere_run.cells[("sphere", method)]
        fields = face_fields(m.positions, m.indices, m.uv, m.position_ids)
        fig, info = uv_figure(m.uv, m.indices, fields, method, shared_scales([fields]), metrics["uv_overlap"])
        tris = _drawn_triangles(fig)
        shown = uv_overlap(tris.reshape(-1, 2), np.arange(tris.size // 2).reshape(-1, 3))
        assert info["exploded"] == (method == "box"), method
        assert shown < OVERLAP_LIMIT, (method, shown)  # what the reader sees never stacks charts
        if method == "box":
            assert "spread apart" in fig.get_suptitle()


def _shown_ticks(axis):
    """Tick labels inside the view limits (matplotlib keeps, but does not draw, the others)."""
    lo, hi = sorted(axis.get_view_interval())
    return [t for loc, t in zip(axis.get_ticklocs(), axis.get_ticklabels(), strict=False) if lo <= loc <= hi]


def _boxes(fig, colorbars):
    """Window extents of every title, label, tick label and colour bar (tight) of ``fig``."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    cb_axes = {cb.ax for cb in colorbars}
    out = []
    if fig.get_suptitle():
        out.append(("suptitle", fig._suptitle.get_window_extent(r)))
    for i, ax in enumerate(a for a in fig.axes if a not in cb_axes):
        texts = [ax.title, ax.xaxis.label, ax.yaxis.label, *_shown_ticks(ax.xaxis), *_shown_ticks(ax.yaxis)]
        out += [(f"ax{i}:{t.get_text()[:12]}", t.get_window_extent(r)) for t in texts if t.get_visible() and t.get_text()]
    out += [(f"colorbar{i}", cb.ax.get_tightbbox(r)) for i, cb in enumerate(colorbars)]
    out += [(f"legend{i}", leg.get_window_extent(r)) for i, leg in enumerate(fig.legends)]
    out += [(f"axes{i}", ax.get_window_extent(r)) for i, ax in enumerate(a for a in fig.axes if a not in cb_axes and a.name == "rectilinear")]
    return out


def _collisions(boxes):
    hits = []
    for (na, a), (nb, b) in itertools.combinations(boxes, 2):
        w = min(a.x1, b.x1) - max(a.x0, b.x0)
        h = min(a.y1, b.y1) - max(a.y0, b.y0)
        if w > 1 and h > 1:
            hits.append((na, nb))
    return hits


def test_titles_labels_and_colour_bars_never_overlap(sphere_run, suzanne_run):
    figs = []
    for run, model in ((sphere_run, "sphere"), (suzanne_run, "suzanne")):
        for (mid, method), m in run.cells.items():
            fields = face_fields(m.positions, m.indices, m.uv, m.position_ids)
            overlap = m.metrics["uv_overlap"]
            fig, info = uv_figure(m.uv, m.indices, fields, f"{model} / {method}: UV layout", None, overlap)
            figs.append((f"{mid}/{method}/uv", fig, info["colorbars"]))
            fig, info, _note = view3d_figure(m.positions, m.indices, fields, f"{model} / {method}: 3D view")
            figs.append((f"{mid}/{method}/3d", fig, info["colorbars"]))
    assert any(f.get_figheight() > f.get_figwidth() for _n, f, _c in figs)  # the stacked (wide-layout) variant is covered
    bars = bar_figure(sphere_run.report)
    figs.append(("bars", bars, []))
    for name, fig, colorbars in figs:
        assert _collisions(_boxes(fig, colorbars)) == [], name
