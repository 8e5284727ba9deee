"""Selection above geometry and metrics: choose a UV method by measuring the candidates.

Nothing in texprep.geometry imports this module, so no import circle: geometry projects,
metrics measures, selection compares. ``best_projection`` is implemented in
texprep.report.best for now; the one-road step moves it here and leaves a re-export there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from texprep.report.best import AS_IS, METRICS, BestProjection, best_projection, lookup
from texprep.types import Mesh, UVLayout

__all__ = ["AS_IS", "METRICS", "BestProjection", "auto_layout", "best_projection"]


def auto_layout(
    mesh: Mesh,
    methods: Sequence[str],
    metric: str,
    options_for: Callable[[str], Any],
) -> UVLayout:
    """The layout of the method with the lowest ``metric``; its stats say what was compared.

    ``options_for(method)`` gives each candidate's UnwrapOptions (tile size, isolation, ...).
    """
    from texprep.geometry.unwrap import UnwrapOptions, project

    best = best_projection(mesh, methods, metric, options={m: options_for(m) for m in methods})
    layout = best.layout
    if layout is None:  # "as-is" won: the file's own UVs as a layout
        layout = project(mesh, UnwrapOptions(method=AS_IS))
    path = METRICS[best.metric]
    chosen = {
        "chosen": best.method,
        "metric": ".".join(path),
        "values": {m: lookup(r, path) for m, r in best.results.items()},
        "errors": dict(best.errors),
    }
    stats = {**layout.stats, "auto": chosen}
    return UVLayout(layout.uv, layout.indices, layout.vmapping, layout.method, layout.chart_ids, stats)
