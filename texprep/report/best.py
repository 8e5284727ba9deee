"""Pick the least-distorted UV method: one measured cell, metric lookup, ranking, recommendation.

``best_projection`` is the API behind ``texprep.best_projection`` (and ``unwrap --method auto``);
the report uses the same ranking helpers for its per-metric highlights and its recommendation.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from texprep.errors import InputError, TexprepError
from texprep.geometry.unwrap import AS_IS, METHODS, UnwrapOptions
from texprep.geometry.unwrap import canonical_method as _canonical
from texprep.types import Mesh, UVLayout

# the method vocabulary (METHODS, AS_IS, AUTO, aliases) is defined once, in geometry/unwrap.py

# metric name -> path into the dict measure()/measure_layout() return; lower is better for all
METRICS: Mapping[str, tuple[str, ...]] = {
    "L2": ("l2_stretch",),
    "Linf": ("linf_stretch",),
    "angle": ("angle", "mean"),
    "area": ("area", "mean_abs_log"),
    "isometric": ("isometric",),
}

# report table columns: (dotted path, label, "low"/"high" is better, or None = not ranked)
COLUMNS: tuple[tuple[str, str, str | None], ...] = (
    ("l2_stretch", "L2 stretch", "low"),
    ("linf_stretch", "Linf stretch", "low"),
    ("angle.mean", "angle K mean", "low"),
    ("angle.p95", "angle K p95", "low"),
    ("area.mean_abs_log", "area |log| mean", "low"),
    ("symmetric_dirichlet.normalized", "sym. Dirichlet", "low"),
    ("isometric", "isometric", "low"),
    ("flipped_faces", "flipped", "low"),
    ("zero_area_faces", "degenerate", None),
    ("charts", "charts", "low"),
    ("seam_length_normalized", "seam length (norm.)", "low"),
    ("packing_efficiency", "packing", "high"),
    ("uv_overlap", "UV overlap", "low"),
    ("texel_density.cv", "texel density CV", "low"),
)

FLIP_PENALTY = 10.0  # recommendation score = L2 * (1 + FLIP_PENALTY * (flipped + overlap fraction))
OVERLAP_LIMIT = 0.01  # UV overlap above 1 % of the covered area is a defect (charts share texels)
# columns ranked only among clean cells (no flips, no overlap): folding one chart is not a cut
CLEAN_ONLY = frozenset({"charts", "seam_length_normalized", "packing_efficiency"})


def canonical_method(name: str) -> str:
    """A method name as every command spells it (``file`` -> ``as-is``); InputError if unknown."""
    return _canonical(name)


def metric_path(metric: str) -> tuple[str, ...]:
    """The dict path of a metric name (L2, Linf, angle, area, isometric; any case)."""
    for name, path in METRICS.items():
        if metric.lower() == name.lower():
            return path
    raise InputError(f"unknown metric {metric!r}; choose from {', '.join(METRICS)}")


def lookup(metrics: Mapping[str, Any] | None, path: str | Sequence[str]) -> float | None:
    """A finite number at ``path`` ("angle.mean" or a tuple) in ``metrics``, else None."""
    value: Any = metrics
    for part in path.split(".") if isinstance(path, str) else path:
        if not isinstance(value, Mapping) or part not in value:
            return None
        value = value[part]
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        return None
    value = float(value)
    return value if np.isfinite(value) else None


def _or_inf(value: float | None) -> float:
    return np.inf if value is None else value


def rank_key(metrics: Mapping[str, Any], path: Sequence[str], order: int) -> tuple[float, ...]:
    """Sort key: the metric, then fewer charts, then shorter seams, then the METHODS order."""
    return (
        _or_inf(lookup(metrics, path)),
        _or_inf(lookup(metrics, ("charts",))),
        _or_inf(lookup(metrics, ("seam_length",))),
        float(order),
    )


def defects(metrics: Mapping[str, Any]) -> dict[str, str]:
    """Column path -> warning for what makes a layout unusable for a unique texture (none: {})."""
    out = {}
    flips = lookup(metrics, ("flipped_faces",)) or 0.0
    if flips > 0:
        out["flipped_faces"] = f"{int(flips)} flipped"
    overlap = lookup(metrics, ("uv_overlap",)) or 0.0
    if overlap > OVERLAP_LIMIT:
        out["uv_overlap"] = f"overlap {overlap:.0%}"
    packing = lookup(metrics, ("packing_efficiency",))
    if packing is not None and (packing > 1.0 + 1e-9 or "uv_overlap" in out):
        out["packing_efficiency"] = "overlapping charts"
    return out


def best_per_column(results: Mapping[str, Mapping[str, Any]]) -> dict[str, list[str]]:
    """For each ranked column, the methods (ties: all of them) with the best finite value.

    Charts, seam length and packing are ranked only among clean cells (no flipped faces, UV
    overlap at most OVERLAP_LIMIT, packing at most 1); a column with no clean cell has no best.
    """
    clean = {m for m, r in results.items() if not defects(r)}
    out: dict[str, list[str]] = {}
    for path, _label, better in COLUMNS:
        if better is None:
            continue
        values = {m: lookup(r, path) for m, r in results.items() if path not in CLEAN_ONLY or m in clean}
        values = {m: v for m, v in values.items() if v is not None}
        if not values:
            out[path] = []
            continue
        target = min(values.values()) if better == "low" else max(values.values())
        out[path] = [m for m, v in values.items() if np.isclose(v, target, rtol=1e-9, atol=1e-12)]
    return out


def recommend(results: Mapping[str, Mapping[str, Any]], order: Sequence[str]) -> dict[str, Any]:
    """The report's rule: lowest L2 * (1 + FLIP_PENALTY * (flipped/faces + UV overlap)); ties as
    in rank_key. Overlap counts only above OVERLAP_LIMIT (rasterisation noise is not a defect)."""
    scored = []
    for method, metrics in results.items():
        l2 = lookup(metrics, ("l2_stretch",))
        if l2 is None:
            continue
        flips = lookup(metrics, ("flipped_faces",)) or 0.0
        faces = lookup(metrics, ("faces",)) or 0.0
        frac = flips / faces if faces > 0 else 0.0
        overlap = lookup(metrics, ("uv_overlap",)) or 0.0
        overlap = overlap if overlap > OVERLAP_LIMIT else 0.0
        score = l2 * (1.0 + FLIP_PENALTY * (frac + overlap))
        idx = order.index(method) if method in order else len(order)
        scored.append(((score, *rank_key(metrics, ("l2_stretch",), idx)[1:]), method, l2, int(flips), frac, overlap))
    if not scored:
        return {"method": None, "score": None, "reason": "no method gave a finite L2 stretch"}
    scored.sort(key=lambda s: s[0])
    key, method, l2, flips, frac, overlap = scored[0]
    faults = ([f"{flips} flipped faces ({frac:.1%})"] if flips else []) + ([f"UV overlap {overlap:.0%}"] if overlap else [])
    if faults:
        reason = f"lowest penalised L2 stretch: {l2:.4g} with {' and '.join(faults)}, score {key[0]:.4g}"
    else:
        reason = f"lowest L2 stretch ({l2:.4g}), no flipped faces, no UV overlap"
    return {"method": method, "score": float(key[0]), "reason": reason}


def surface_area(mesh: Mesh) -> float:
    from texprep.geometry.validate import face_areas

    return float(face_areas(mesh.positions, mesh.indices).sum())


def check_measurable(mesh: Mesh) -> None:
    """InputError for a model no method can measure (no faces, zero or non-finite area)."""
    if mesh.n_faces == 0:
        raise InputError("model has no faces", mesh.name)
    if not np.isfinite(mesh.positions).all():
        raise InputError("model has NaN or infinite vertex positions", mesh.name)
    if not surface_area(mesh) > 0:
        raise InputError("model has zero surface area (every face is degenerate)", mesh.name)


@dataclass(frozen=True, eq=False)
class Measured:
    """One method on one mesh: its metrics and the UV geometry they were measured on."""

    method: str
    metrics: dict[str, Any]
    positions: np.ndarray = field(repr=False)  # per UV vertex
    indices: np.ndarray = field(repr=False)
    uv: np.ndarray = field(repr=False)
    layout: UVLayout | None = field(default=None, repr=False)

    @property
    def position_ids(self) -> np.ndarray | None:
        """Which UV vertices are one surface point (the layout's vmapping; None: weld by position)."""
        return None if self.layout is None else self.layout.vmapping


def measure_method(mesh: Mesh, method: str, options: UnwrapOptions | None = None) -> Measured:
    """Project ``mesh`` with ``method`` (or take its own UVs for "as-is") and measure it."""
    from texprep.metrics.distortion import measure

    method = canonical_method(method)
    check_measurable(mesh)
    if method == AS_IS:
        if mesh.uvs is None:
            raise InputError("model has no UVs, so there is nothing to report as-is", mesh.name)
        _check_uv(mesh.uvs, mesh.name)
        return Measured(method, _with_overlap(measure(mesh), mesh.uvs, mesh.indices), mesh.positions, mesh.indices, mesh.uvs)
    opts = options or UnwrapOptions(method=method)
    opts = replace(opts, method=method, tangents=False, label=opts.label or mesh.name)
    from texprep.geometry.unwrap import project

    layout = project(mesh, opts)
    _check_uv(layout.uv, mesh.name)
    # charts and seams weld by position, as unwrap's summary does (docs/unwrap.md)
    positions = mesh.positions[layout.vmapping]
    metrics = _with_overlap(measure(positions, layout.indices, layout.uv, texel_aspect=opts.texel_aspect), layout.uv, layout.indices)
    return Measured(method, metrics, mesh.positions[layout.vmapping], layout.indices, layout.uv, layout)


def _with_overlap(metrics: Mapping[str, Any], uv: np.ndarray, indices: np.ndarray) -> dict[str, Any]:
    from texprep.metrics.overlap import uv_overlap

    return {**metrics, "uv_overlap": uv_overlap(uv, indices)}


def _check_uv(uv: np.ndarray, name: str) -> None:
    bad = int((~np.isfinite(uv)).any(axis=1).sum())
    if bad:
        raise InputError(f"{bad} vertices have NaN or infinite UVs", name)


def error_text(exc: BaseException) -> str:
    """One line naming the failure: the TexprepError message, or type: message for a bug."""
    if isinstance(exc, TexprepError):
        return exc.message
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


@dataclass(frozen=True, eq=False)
class BestProjection:
    """What best_projection found; unpacks as ``method, results = best_projection(mesh)``.

    ``results`` maps each method that worked to its metrics dict, ``errors`` each method that
    failed to its one-line error, ``value`` is the winning metric value, ``layout`` its UVLayout
    (None for "as-is").
    """

    method: str
    metric: str
    value: float
    results: Mapping[str, Mapping[str, Any]]
    errors: Mapping[str, str]
    layout: UVLayout | None = field(default=None, repr=False)

    def __iter__(self) -> Iterator[Any]:
        yield self.method
        yield self.results


def best_projection(
    mesh: Mesh,
    methods: Sequence[str] = METHODS,
    metric: str = "L2",
    *,
    tile_size: float = 1.0,
    options: Mapping[str, UnwrapOptions] | None = None,
) -> BestProjection:
    """Project ``mesh`` with each method (no tangents), measure, return the lowest ``metric``.

    Methods that fail (NativeCrash from xatlas, InputError, ...) are skipped and recorded in
    ``errors``; ties go to fewer charts, then a shorter seam, then the order of ``methods``.
    Raises InputError if no method could be measured.
    """
    path = metric_path(metric)
    names = list(dict.fromkeys(canonical_method(m) for m in methods))
    if not names:
        raise InputError("no methods to try")
    check_measurable(mesh)
    results: dict[str, Mapping[str, Any]] = {}
    errors: dict[str, str] = {}
    layouts: dict[str, UVLayout | None] = {}
    for name in names:
        opts = (options or {}).get(name) or UnwrapOptions(method=name if name != AS_IS else "spherical", tile_size=tile_size)
        try:
            cell = measure_method(mesh, name, opts)
        except Exception as exc:  # one method failing must not stop the others
            errors[name] = error_text(exc)
            continue
        results[name], layouts[name] = cell.metrics, cell.layout
    if not results:
        detail = "; ".join(f"{m}: {e}" for m, e in errors.items())
        raise InputError(f"no UV method could be measured ({detail})", mesh.name)
    winner = min(results, key=lambda m: rank_key(results[m], path, names.index(m)))
    return BestProjection(
        method=winner,
        metric=next(k for k, v in METRICS.items() if v == path),
        value=_or_inf(lookup(results[winner], path)),
        results=results,
        errors=errors,
        layout=layouts[winner],
    )
