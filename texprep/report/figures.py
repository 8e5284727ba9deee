"""Report figures (matplotlib, Agg, no pyplot state): per-face heat maps in UV and 3D, bar chart.

Every function returns PNG bytes; ``draw_all`` names them ``images/<model>__<method>_uv.png``,
``..._3d.png`` and ``images/methods.png`` and records the names and captions in the report.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from texprep.errors import require

MAX_3D_FACES = 20000  # Poly3DCollection gets slow beyond this; decimate bigger meshes
# per-face field of FaceDistortion, panel title, colormap, centred on 0 (diverging)?
FIELDS = (
    ("stretch", "stretch (L2 per face)", "viridis", False),
    ("K", "angle distortion K", "magma", False),
    ("log_area", "log area ratio", "coolwarm", True),
)
BAR_METRICS = (("l2_stretch", "L2 stretch"), ("angle.mean", "angle K mean"), ("area.mean_abs_log", "area |log| mean"))


def _figure(width: float, height: float):
    require("matplotlib", "report")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")  # titles and bars never collide
    FigureCanvasAgg(fig)
    return fig


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


@dataclass(frozen=True)
class Scale:
    """One colour scale for one field of one model, shared by the heat maps of every method."""

    vmin: float
    vmax: float
    log: bool = False

    def norm(self):
        from matplotlib.colors import LogNorm, Normalize

        return LogNorm(self.vmin, self.vmax) if self.log else Normalize(self.vmin, self.vmax)

    def as_dict(self) -> dict[str, Any]:
        return {"min": self.vmin, "max": self.vmax, "scale": "log" if self.log else "linear"}


def field_scale(values: np.ndarray, centred: bool) -> Scale:
    """1st-99th percentile colour range; logarithmic when a positive field spans over 10x."""
    finite = values[np.isfinite(values)]
    if not finite.size:
        return Scale(0.0, 1.0)
    if centred:
        lim = max(float(np.percentile(np.abs(finite), 99)), 1e-3)
        return Scale(-lim, lim)
    lo, hi = (float(v) for v in np.percentile(finite, [1, 99]))
    if lo > 0 and hi > 10 * lo:
        return Scale(lo, hi, log=True)  # heavy tails (poles, caps) would wash out a linear scale
    return Scale(lo, hi if hi > lo else lo + 1e-6)


def shared_scales(fields_by_method: Iterable[dict[str, np.ndarray]]) -> dict[str, Scale]:
    """Per field, one scale over the faces of every method of a model, so colours compare."""
    groups = list(fields_by_method)
    out = {}
    for key, _label, _cmap, centred in FIELDS:
        parts = [f[key] for f in groups if key in f]
        out[key] = field_scale(np.concatenate(parts) if parts else np.empty(0), centred)
    return out


def _colorbar(fig, mappable, ax, scale: Scale, shrink: float):
    """A colour bar with plain-number ticks (log scales: 1-2-5 steps, no crowded minor labels)."""
    from matplotlib.ticker import LogLocator, NullFormatter, StrMethodFormatter

    cb = fig.colorbar(mappable, ax=ax, shrink=shrink)
    if scale.log:
        cb.ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        cb.ax.yaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
        cb.ax.yaxis.set_minor_formatter(NullFormatter())
    cb.ax.tick_params(labelsize=8)
    return cb


def _limits(norm) -> tuple[float, float, str]:
    """(vmin, vmax, kind) of a norm as drawn, for tests and the report to check."""
    from matplotlib.colors import LogNorm

    return float(norm.vmin), float(norm.vmax), "log" if isinstance(norm, LogNorm) else "linear"


def _cmap(name: str):
    from matplotlib import colormaps

    return colormaps[name].with_extremes(bad="0.6")  # degenerate faces (NaN metric) are grey


def face_fields(positions: np.ndarray, indices: np.ndarray, uv: np.ndarray, position_ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The per-face arrays the heat maps show (degenerate faces NaN) and each face's chart id."""
    from texprep.metrics.distortion import face_distortion

    fd = face_distortion(positions, indices, uv, position_ids=position_ids)
    out = {}
    for key, *_ in FIELDS:
        vals = np.asarray(getattr(fd, key), dtype=np.float64).copy()
        degenerate = getattr(fd, "degenerate", None)
        if degenerate is not None:
            vals[np.asarray(degenerate, dtype=bool)] = np.nan
        out[key] = vals
    out["chart_id"] = np.asarray(fd.chart_id, dtype=np.int64)
    return out


def explode_charts(tris: np.ndarray, chart_id: np.ndarray) -> np.ndarray:
    """Each chart moved to its own place (shelf packing of chart boxes), for display only."""
    order = np.argsort(chart_id, kind="stable")
    ids, starts = np.unique(chart_id[order], return_index=True)
    lo = np.minimum.reduceat(tris[order].min(axis=1), starts)
    hi = np.maximum.reduceat(tris[order].max(axis=1), starts)
    size = hi - lo
    gap = 0.04 * float(np.sqrt(np.mean(size[:, 0] * size[:, 1])) or size.max() or 1.0)
    boxes = (size[:, 0] + gap) * (size[:, 1] + gap)
    row_limit = max(1.2 * float(np.sqrt(boxes.sum())), float(size[:, 0].max()))  # a roughly square result
    shift = np.zeros_like(lo)
    x = y = row_h = 0.0
    for c in np.argsort(-size[:, 1], kind="stable"):  # tallest first: rows stay tight
        if x > 0 and x + size[c, 0] > row_limit:
            x, y, row_h = 0.0, y - row_h - gap, 0.0
        shift[c] = (x, y - size[c, 1]) - lo[c]
        x += size[c, 0] + gap
        row_h = max(row_h, size[c, 1])
    where = np.searchsorted(ids, chart_id)
    return tris + shift[where][:, None, :]


def _display_tris(uv, indices, chart_id, overlap: float | None) -> tuple[np.ndarray, bool]:
    """The triangles to draw and whether charts were spread apart (when the layout overlaps)."""
    from texprep.metrics.overlap import uv_overlap
    from texprep.report.best import OVERLAP_LIMIT

    tris = uv[indices]
    if overlap is None or overlap <= OVERLAP_LIMIT or chart_id is None or len(np.unique(chart_id)) < 2:
        return tris, False
    spread = explode_charts(tris, chart_id)
    after = uv_overlap(spread.reshape(-1, 2), np.arange(3 * len(tris)).reshape(-1, 3))
    if after is not None and after < 0.5 * overlap:  # spreading helps only if charts overlap each other
        return spread, True
    return tris, False


def uv_figure(uv, indices, fields, title, scales: dict[str, Scale] | None = None, overlap: float | None = None):
    """The UV heat-map figure and what it drew: {"scales", "exploded", "colorbars"}."""
    from matplotlib.collections import PolyCollection

    scales = scales or shared_scales([fields])
    tris, exploded = _display_tris(np.asarray(uv), np.asarray(indices), fields.get("chart_id"), overlap)
    pts = tris.reshape(-1, 2)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    tall = span[0] / span[1] > 1.6  # wide layouts (spherical, cylindrical) read better stacked
    fig = _figure(9.0, 3 * max(1.8, 7.5 * span[1] / span[0]) + 1.2) if tall else _figure(15, 5)
    pad = 0.02 * float(span.max())
    colorbars, drawn = [], {}
    for i, (key, label, cmap, _centred) in enumerate(FIELDS):
        ax = fig.add_subplot(3, 1, i + 1) if tall else fig.add_subplot(1, 3, i + 1)
        coll = PolyCollection(tris, array=fields[key], cmap=_cmap(cmap), norm=scales[key].norm(), linewidths=0, antialiased=False)
        ax.add_collection(coll)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=10)
        if exploded:
            ax.set_xticks([])
            ax.set_yticks([])
        else:
            ax.set_xlabel("u (tiles)", fontsize=8)
            ax.set_ylabel("v", fontsize=8)
            ax.tick_params(labelsize=7)
        colorbars.append(_colorbar(fig, coll, ax, scales[key], 0.9))
        drawn[key] = _limits(coll.norm)
    note = ""
    if exploded:
        note = f"\ncharts spread apart for display: in UV space {overlap:.0%} of the covered area is covered more than once"
    elif overlap is not None and overlap > 0.01:
        note = f"\n{overlap:.0%} of the covered UV area is covered more than once (folds)"
    fig.suptitle(title + note, fontsize=11)
    return fig, {"scales": scales, "drawn": drawn, "exploded": exploded, "colorbars": colorbars}


def uv_heatmaps(uv, indices, fields, title, scales: dict[str, Scale] | None = None, overlap: float | None = None) -> tuple[bytes, dict[str, Any]]:
    """Three panels: the UV layout's triangles coloured by stretch, K and log area ratio."""
    fig, info = uv_figure(uv, indices, fields, title, scales, overlap)
    return _png(fig), {k: info[k] for k in ("scales", "drawn", "exploded")}


def decimate(positions: np.ndarray, indices: np.ndarray, limit: int = MAX_3D_FACES):
    """At most ``limit`` faces by vertex clustering on a grid; returns (positions, indices, kept).

    ``kept`` indexes the source faces that survive, so per-face values carry over unchanged.
    """
    if len(indices) <= limit:
        return positions, indices, np.arange(len(indices))
    p0, p1, p2 = (positions[indices[:, k]] for k in range(3))
    area = 0.5 * float(np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1).sum())
    cell = np.sqrt(max(area, 1e-300) / (limit / 2.0))  # closed meshes: about 2 faces per vertex
    for _ in range(12):
        _, inv = np.unique(np.floor(positions / cell).astype(np.int64), axis=0, return_inverse=True)
        f = inv.reshape(-1)[indices]
        ok = np.flatnonzero((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))
        _, first = np.unique(np.sort(f[ok], axis=1), axis=0, return_index=True)
        kept = np.sort(ok[first])
        if len(kept) <= limit:
            break
        cell *= 1.25
    inv = inv.reshape(-1)
    counts = np.bincount(inv).astype(np.float64)[:, None]
    centres = np.stack([np.bincount(inv, positions[:, k]) for k in range(3)], axis=1) / counts
    return centres, inv[indices[kept]], kept


def view3d_figure(positions, indices, fields, title, scales: dict[str, Scale] | None = None):
    """Three 3D views (Y up) coloured per face and lightly shaded: (figure, info, caption note)."""
    from matplotlib.cm import ScalarMappable
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    scales = scales or shared_scales([fields])
    pos, idx, keep = decimate(positions, indices)
    # rotate Y-up (OBJ/glTF) to matplotlib's Z-up: (x, y, z) -> (x, -z, y)
    p = pos[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    tris = p[idx]
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    shade = 0.55 + 0.45 * np.abs(normal @ np.array([0.3, -0.6, 0.75]) / np.linalg.norm([0.3, -0.6, 0.75]))
    lo, hi = p.min(axis=0), p.max(axis=0)
    fig = _figure(15, 5.2)
    colorbars, drawn = [], {}
    for i, (key, label, cmap_name, _centred) in enumerate(FIELDS):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        values, cmap, norm = fields[key][keep], _cmap(cmap_name), scales[key].norm()
        rgba = cmap(norm(np.ma.masked_invalid(values)))
        rgba[:, :3] *= shade[:, None]
        ax.add_collection3d(Poly3DCollection(tris, facecolors=rgba, linewidths=0))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(np.maximum(hi - lo, 1e-9 * max(float((hi - lo).max()), 1.0)))
        ax.view_init(elev=15, azim=-60)
        ax.set_axis_off()
        ax.set_title(label, fontsize=10)
        colorbars.append(_colorbar(fig, ScalarMappable(norm=norm, cmap=cmap), ax, scales[key], 0.6))
        drawn[key] = _limits(norm)
    fig.suptitle(title, fontsize=11)
    note = "all faces shown" if len(keep) == len(indices) else f"decimated for speed (vertex clustering) to {len(keep):,} of {len(indices):,} faces"
    return fig, {"scales": scales, "drawn": drawn, "colorbars": colorbars}, note


def view3d_heatmaps(positions, indices, fields, title, scales: dict[str, Scale] | None = None) -> tuple[bytes, str]:
    """The 3D figure as PNG bytes and its caption note (all faces shown, or decimated)."""
    fig, info, note = view3d_figure(positions, indices, fields, title, scales)
    return _png(fig), note, info["drawn"]


def bar_chart(report: dict[str, Any]) -> bytes:
    """Grouped bars: per metric panel, models on x, one bar per method; failed cells marked x."""
    return _png(bar_figure(report))


def bar_figure(report: dict[str, Any]):
    """The bar chart's figure (see bar_chart)."""
    from texprep.select import lookup

    models = report["models"]
    methods = report["methods"]
    fig = _figure(max(12.0, 3 * (1.1 * len(models) + 1.5)), 5.0)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(models))
    for i, (path, label) in enumerate(BAR_METRICS):
        ax = fig.add_subplot(1, len(BAR_METRICS), i + 1)
        shown = []
        for j, method in enumerate(methods):
            vals, failed = [], []
            for k, row in enumerate(models):
                cell = next((c for c in row["cells"] if c["method"] == method), None)
                v = lookup(cell["metrics"], path) if cell and cell["status"] == "ok" else None
                vals.append(np.nan if v is None else v)
                if cell is not None and v is None:
                    failed.append(k)
            pos = x - 0.4 + width * (j + 0.5)
            ax.bar(pos, vals, width, label=method, color=f"C{j}")
            shown += [v for v in vals if np.isfinite(v)]
            for k in failed:
                ax.plot(pos[k], 0.02, marker="x", color=f"C{j}", markersize=7, transform=ax.get_xaxis_transform())
        positive = [v for v in shown if v > 0]
        if positive and max(positive) / min(positive) > 30:
            ax.set_yscale("log")  # spherical stretch can dwarf the rest
        ax.set_xticks(x, [row["name"] for row in models], rotation=30, ha="right", fontsize=8)
        ax.set_title(f"{label} (lower is better)", fontsize=10)
        ax.tick_params(axis="y", labelsize=8)
    handles, labels = fig.axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=8)  # never over a bar
    fig.suptitle("UV methods compared across models (x: that cell failed)", fontsize=11)
    return fig


def _cell_figures(args) -> tuple:
    """One cell's two figures (UV layout, 3D view): a module-level function, so a pool can run it."""
    from texprep.select import error_text

    uv, positions, indices, f, title, scales, overlap = args
    try:
        uv_png, info = uv_heatmaps(uv, indices, f, f"{title}: UV layout", scales, overlap)
        png, note, limits3d = view3d_heatmaps(positions, indices, f, f"{title}: 3D view", scales)
    except Exception as exc:  # a figure that cannot be drawn must not lose the report
        return ("error", error_text(exc))
    return ("ok", uv_png, info, png, note, limits3d)


def draw_model(row: dict[str, Any], run, map_cells: Callable = map) -> tuple[dict[str, bytes], dict[str, dict[str, Any]]]:
    """Every method of one report row on the same colour scales: (PNGs by name, per method what
    was drawn: {"uv": limits, "view3d": limits, "exploded"}). Fills the row's "scales" and each
    cell's "images" in place; a method whose figures fail gets {"error"} and no PNG.
    ``map_cells(fn, items)``: how the cells' figures are drawn (a process pool's map: in parallel)."""
    from texprep.select import error_text, lookup

    fields: dict[str, dict[str, np.ndarray]] = {}
    for cell in row["cells"]:  # every method's per-face values first: the scales need them all
        measured = run.cells.get((row["id"], cell["method"]))
        if measured is None:
            continue
        try:
            fields[cell["method"]] = face_fields(measured.positions, measured.indices, measured.uv, measured.position_ids)
        except Exception as exc:  # a figure that cannot be drawn must not lose the report
            cell["images"] = {"error": error_text(exc)}
    scales = shared_scales(fields.values())
    if fields:
        row["scales"] = {key: scale.as_dict() for key, scale in scales.items()}
    out: dict[str, bytes] = {}
    drawn: dict[str, dict[str, Any]] = {}
    todo = []
    for cell in row["cells"]:
        measured = run.cells.get((row["id"], cell["method"]))
        if measured is None or cell["method"] not in fields:
            continue
        title = f"{row['name']} / {cell['method']}"
        overlap = lookup(cell["metrics"], ("uv_overlap",))
        todo.append((cell, title, (measured.uv, measured.positions, measured.indices, fields[cell["method"]], title,
                                   scales, overlap)))
    for (cell, title, _), result in zip(todo, map_cells(_cell_figures, [t[2] for t in todo]), strict=True):
        if result[0] == "error":
            cell["images"] = {"error": result[1]}
            continue
        _, uv_png, info, png, note, limits3d = result
        stem = f"images/{row['id']}__{cell['method']}"
        out[f"{stem}_uv.png"], out[f"{stem}_3d.png"] = uv_png, png  # both or neither
        drawn[cell["method"]] = {"uv": info["drawn"], "view3d": limits3d, "exploded": info["exploded"]}
        spread = "; UV: charts spread apart for display because they overlap in UV space" if info["exploded"] else ""
        cell["images"] = {
            "uv": f"{stem}_uv.png",
            "view3d": f"{stem}_3d.png",
            "caption": f"{title}: per-face stretch, angle distortion K and log area ratio, on the colour "
            f"scales shared by every method of this model{spread}; 3D view: {note}",
        }
    return out, drawn


def draw_all(run, progress: Callable[[int, int, str], None] | None = None, workers: int = 1) -> dict[str, bytes]:
    """Draw every figure of ``run``; fills each cell's "images", each model's "scales" and
    report["images"] in place. ``workers`` > 1: the cells' figures in that many processes
    (matplotlib holds the GIL; the bytes are the same, each figure is drawn alone)."""
    say = progress or (lambda _d, _t, _w: None)
    report = run.report
    out: dict[str, bytes] = {}
    total = len(run.cells) + 1
    done = 0
    with _pool(min(workers, len(run.cells))) as map_cells:
        for row in report["models"]:
            say(done, total, f"drawing {row['name']}")
            images, _drawn = draw_model(row, run, map_cells)
            out.update(images)
            done += sum((row["id"], c["method"]) in run.cells for c in row["cells"])
    say(done, total, "drawing bar chart")
    out["images/methods.png"] = bar_chart(report)
    report["images"] = {"methods": "images/methods.png"}
    say(total, total, "figures done")
    return out


class _pool:
    """``map`` here (one worker), else a process pool's map (shut down on leaving)."""

    def __init__(self, workers: int) -> None:
        self.workers, self.executor = workers, None

    def __enter__(self) -> Callable:
        if self.workers <= 1:
            return map
        import multiprocessing
        import threading
        from concurrent.futures import ProcessPoolExecutor

        # fork: matplotlib is loaded already; with other threads alive forking is unsafe
        method = "fork" if threading.active_count() == 1 else "forkserver"
        self.executor = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context(method))
        return self.executor.map

    def __exit__(self, *exc: object) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
