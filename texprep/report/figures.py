"""Report figures (matplotlib, Agg, no pyplot state): per-face heat maps in UV and 3D, bar chart.

Every function returns PNG bytes; ``draw_all`` names them ``images/<model>__<method>_uv.png``,
``..._3d.png`` and ``images/methods.png`` and records the names and captions in the report.
"""

from __future__ import annotations

import io
from collections.abc import Callable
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

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _norm(values: np.ndarray, centred: bool):
    """1st-99th percentile colour range; logarithmic when a positive field spans over 10x."""
    from matplotlib.colors import LogNorm, Normalize

    finite = values[np.isfinite(values)]
    if not finite.size:
        return Normalize(0.0, 1.0)
    if centred:
        lim = max(float(np.percentile(np.abs(finite), 99)), 1e-3)
        return Normalize(-lim, lim)
    lo, hi = (float(v) for v in np.percentile(finite, [1, 99]))
    if lo > 0 and hi > 10 * lo:
        return LogNorm(lo, hi)  # heavy tails (poles, caps) would wash out a linear scale
    return Normalize(lo, hi if hi > lo else lo + 1e-6)


def _cmap(name: str):
    from matplotlib import colormaps

    return colormaps[name].with_extremes(bad="0.6")  # degenerate faces (NaN metric) are grey


def face_fields(positions: np.ndarray, indices: np.ndarray, uv: np.ndarray, position_ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The per-face arrays the heat maps show (degenerate faces NaN), from face_distortion."""
    from texprep.metrics.distortion import face_distortion

    fd = face_distortion(positions, indices, uv, position_ids=position_ids)
    out = {}
    for key, *_ in FIELDS:
        vals = np.asarray(getattr(fd, key), dtype=np.float64).copy()
        degenerate = getattr(fd, "degenerate", None)
        if degenerate is not None:
            vals[np.asarray(degenerate, dtype=bool)] = np.nan
        out[key] = vals
    return out


def uv_heatmaps(uv: np.ndarray, indices: np.ndarray, fields: dict[str, np.ndarray], title: str) -> bytes:
    """Three panels: the UV layout's triangles coloured by stretch, K and log area ratio."""
    from matplotlib.collections import PolyCollection

    fig = _figure(15, 5)
    tris = uv[indices]
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    pad = 0.02 * max(float((hi - lo).max()), 1e-9)
    for i, (key, label, cmap, centred) in enumerate(FIELDS):
        ax = fig.add_subplot(1, 3, i + 1)
        coll = PolyCollection(tris, array=fields[key], cmap=_cmap(cmap), norm=_norm(fields[key], centred), linewidths=0, antialiased=False)
        ax.add_collection(coll)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("u (tiles)", fontsize=8)
        ax.set_ylabel("v", fontsize=8)
        ax.tick_params(labelsize=7)
        fig.colorbar(coll, ax=ax, shrink=0.8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return _png(fig)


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


def view3d_heatmaps(positions: np.ndarray, indices: np.ndarray, fields: dict[str, np.ndarray], title: str) -> tuple[bytes, str]:
    """Three 3D views (Y up) coloured per face and lightly shaded; returns (png, caption note)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    pos, idx, keep = decimate(positions, indices)
    # rotate Y-up (OBJ/glTF) to matplotlib's Z-up: (x, y, z) -> (x, -z, y)
    p = pos[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    tris = p[idx]
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    shade = 0.55 + 0.45 * np.abs(normal @ np.array([0.3, -0.6, 0.75]) / np.linalg.norm([0.3, -0.6, 0.75]))
    lo, hi = p.min(axis=0), p.max(axis=0)
    fig = _figure(15, 5.2)
    for i, (key, label, cmap_name, centred) in enumerate(FIELDS):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        values, cmap, norm = fields[key][keep], _cmap(cmap_name), _norm(fields[key], centred)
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
        from matplotlib.cm import ScalarMappable

        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.6)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    note = "all faces shown" if len(keep) == len(indices) else f"decimated for speed (vertex clustering) to {len(keep):,} of {len(indices):,} faces"
    return _png(fig), note


def bar_chart(report: dict[str, Any]) -> bytes:
    """Grouped bars: per metric panel, models on x, one bar per method; failed cells marked x."""
    from texprep.report.best import lookup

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
    fig.axes[0].legend(fontsize=8)
    fig.suptitle("UV methods compared across models (x: that cell failed)", fontsize=11)
    fig.tight_layout()
    return _png(fig)


def draw_all(run, progress: Callable[[int, int, str], None] | None = None) -> dict[str, bytes]:
    """Draw every figure of ``run``; fills each cell's "images" and report["images"] in place."""
    from texprep.report.best import error_text

    say = progress or (lambda _d, _t, _w: None)
    report = run.report
    out: dict[str, bytes] = {}
    total = len(run.cells) + 1
    done = 0
    for row in report["models"]:
        for cell in row["cells"]:
            measured = run.cells.get((row["id"], cell["method"]))
            if measured is None:
                continue
            say(done, total, f"drawing {row['name']} / {cell['method']}")
            stem = f"images/{row['id']}__{cell['method']}"
            title = f"{row['name']} / {cell['method']}"
            try:
                fields = face_fields(measured.positions, measured.indices, measured.uv, measured.position_ids)
                out[f"{stem}_uv.png"] = uv_heatmaps(measured.uv, measured.indices, fields, f"{title}: UV layout")
                png, note = view3d_heatmaps(measured.positions, measured.indices, fields, f"{title}: 3D view")
                out[f"{stem}_3d.png"] = png
                cell["images"] = {
                    "uv": f"{stem}_uv.png",
                    "view3d": f"{stem}_3d.png",
                    "caption": f"{title}: per-face stretch, angle distortion K and log area ratio; 3D view: {note}",
                }
            except Exception as exc:  # a figure that cannot be drawn must not lose the report
                cell["images"] = {"error": error_text(exc)}
            done += 1
    say(done, total, "drawing bar chart")
    out["images/methods.png"] = bar_chart(report)
    report["images"] = {"methods": "images/methods.png"}
    say(total, total, "figures done")
    return out
