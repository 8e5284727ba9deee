"""Selection above geometry and metrics: choose a UV method by measuring the candidates.

Nothing in texprep.geometry or texprep.metrics imports this module (tests/test_one_road.py
walks the imports), so there is no import circle: geometry projects, metrics measures,
selection compares. ``best_projection`` is ``texprep.best_projection``; the stage ``uv.auto``
runs ``auto_layout``; the report measures its cells with ``measure_method``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from texprep import registry  # stages are run by name: this module imports no texprep.stages
from texprep.context import RunContext
from texprep.errors import InputError, TexprepError
from texprep.geometry.unwrap import AS_IS, METHODS, canonical_method
from texprep.types import Asset, Mesh, UVLayout

__all__ = [
    "AS_IS", "METHODS", "METRICS", "BestProjection", "Measured", "auto_layout", "best_projection",
    "check_measurable", "error_text", "lookup", "measure_method", "metric_path", "rank_key", "uv_stage",
]

# metric name -> path into the dict measure()/measure_layout() return; lower is better for all
METRICS: Mapping[str, tuple[str, ...]] = {
    "L2": ("l2_stretch",),
    "Linf": ("linf_stretch",),
    "angle": ("angle", "mean"),
    "area": ("area", "mean_abs_log"),
    "isometric": ("isometric",),
}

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


def uv_stage(options: Any) -> registry.Stage:
    """The registered ``uv.METHOD`` stage of one method's options (texprep.uv_options)."""
    return registry.Stage(f"uv.{options.method}", options)


def measure_method(mesh: Mesh, method: str, options: Any = None, ctx: RunContext | None = None) -> Measured:
    """One cell: the stages ``uv.METHOD -> metrics`` on ``mesh`` (``uv.as-is`` for its own UVs).

    Run by the one runner (texprep.registry.run), as report cells, best_projection and uv.auto
    all are. Metrics weld seams by position, as unwrap's summary does (docs/unwrap.md), and add
    the UV overlap. ``options``: ``method``'s (texprep.uv_options; None: its defaults). ``ctx``
    gives xatlas its run settings (the label defaults to the mesh).
    """
    from texprep.uv_options import uv_options

    method = canonical_method(method)
    check_measurable(mesh)
    if method == AS_IS:
        if mesh.uvs is None:
            raise InputError("model has no UVs, so there is nothing to report as-is", mesh.name)
        _check_uv(mesh.uvs, mesh.name)
        uv = registry.make("uv.as-is")
    else:
        if options is not None and options.method != method:
            raise ValueError(f"options of {options.method} given for method {method}")
        uv = uv_stage(options or uv_options(method))
    ctx = ctx or RunContext()
    stages = [uv, registry.make("metrics", weld="position", overlap=True)]
    asset = registry.run(stages, Asset(mesh=mesh), replace(ctx, label=ctx.label or mesh.name))
    out = asset.mesh
    _check_uv(out.uvs, mesh.name)
    layout = None if method == AS_IS else asset.uv_layout
    return Measured(method, dict(asset.metrics.uv), out.positions, out.indices, out.uvs, layout)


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
    options: Mapping[str, Any] | None = None,
    ctx: RunContext | None = None,
) -> BestProjection:
    """Project ``mesh`` with each method (no tangents), measure, return the lowest ``metric``.

    Methods that fail (NativeCrash from xatlas, InputError, ...) are skipped and recorded in
    ``errors``; ties go to fewer charts, then a shorter seam, then the order of ``methods``.
    Raises InputError if no method could be measured. ``options``: a method's options
    (texprep.uv_options) by name, else its defaults with ``tile_size``. ``ctx``: run settings.
    """
    from texprep.uv_options import uv_options

    path = metric_path(metric)
    names = list(dict.fromkeys(canonical_method(m) for m in methods))
    if not names:
        raise InputError("no methods to try")
    check_measurable(mesh)
    results: dict[str, Mapping[str, Any]] = {}
    errors: dict[str, str] = {}
    layouts: dict[str, UVLayout | None] = {}
    for name in names:
        opts = (options or {}).get(name) or (uv_options(name) if name == AS_IS else uv_options(name, tile_size=tile_size))
        try:
            cell = measure_method(mesh, name, opts, ctx)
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


def auto_layout(
    mesh: Mesh,
    methods: Sequence[str],
    metric: str,
    options_for: Callable[[str], Any],
    ctx: RunContext | None = None,
) -> UVLayout:
    """The layout of the method with the lowest ``metric``; its stats say what was compared.

    ``options_for(method)`` gives each candidate's options (texprep.uv_options.candidate_options).
    """
    from texprep.geometry.unwrap import project
    from texprep.uv_options import AsIsOptions

    best = best_projection(mesh, methods, metric, options={m: options_for(m) for m in methods}, ctx=ctx)
    layout = best.layout
    if layout is None:  # "as-is" won: the file's own UVs as a layout
        layout = project(mesh, AsIsOptions())
    path = METRICS[best.metric]
    chosen = {
        "chosen": best.method,
        "metric": ".".join(path),
        "values": {m: lookup(r, path) for m, r in best.results.items()},
        "errors": dict(best.errors),
    }
    stats = {**layout.stats, "auto": chosen}
    return UVLayout(layout.uv, layout.indices, layout.vmapping, layout.method, layout.chart_ids, stats)
