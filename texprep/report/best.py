"""The report's ranking: per-column highlights, defects and the recommendation.

Measuring and choosing a method (``best_projection``, ``measure_method``, ``METRICS``) live in
texprep.select, above geometry and metrics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from texprep.select import lookup, rank_key

# the method vocabulary (METHODS, AS_IS, AUTO, aliases) is defined once, in geometry/unwrap.py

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


# when UV overlap is a defect (issue 22: a tiling pack's overlapping charts cost nothing)
OVERLAP_RULES = {
    "unique": f"UV overlap above {OVERLAP_LIMIT:.0%} is a defect: no tiling pack was given, so the layout may "
              "carry a unique texture or a bake, where overlapping charts share texels",
    "tiling": "UV overlap is not a defect: the pack tiles, so overlapping charts repeat the same texels at no cost",
}


def overlap_rule(pack: Mapping[str, Any] | None, *, baking: bool = False) -> str:
    """"tiling" for a tiling pack (unless the layout is for baking), else "unique"."""
    return "tiling" if pack and pack.get("tiles", True) and not baking else "unique"


def defects(metrics: Mapping[str, Any], rule: str = "unique") -> dict[str, str]:
    """Column path -> warning for what makes a layout unusable (none: {}); under the "tiling"
    rule (OVERLAP_RULES) overlap and the packing above 1 it causes are not defects."""
    out = {}
    flips = lookup(metrics, ("flipped_faces",)) or 0.0
    if flips > 0:
        out["flipped_faces"] = f"{int(flips)} flipped"
    if rule == "tiling":
        return out
    overlap = lookup(metrics, ("uv_overlap",)) or 0.0
    if overlap > OVERLAP_LIMIT:
        out["uv_overlap"] = f"overlap {overlap:.0%}"
    packing = lookup(metrics, ("packing_efficiency",))
    if packing is not None and (packing > 1.0 + 1e-9 or "uv_overlap" in out):
        out["packing_efficiency"] = "overlapping charts"
    return out


def best_per_column(results: Mapping[str, Mapping[str, Any]], rule: str = "unique") -> dict[str, list[str]]:
    """For each ranked column, the methods (ties: all of them) with the best finite value.

    Charts, seam length and packing are ranked only among clean cells (no flipped faces, UV
    overlap at most OVERLAP_LIMIT, packing at most 1); a column with no clean cell has no best.
    """
    clean = {m for m, r in results.items() if not defects(r, rule)}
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


def recommend(results: Mapping[str, Mapping[str, Any]], order: Sequence[str], rule: str = "unique") -> dict[str, Any]:
    """The report's rule: lowest L2 * (1 + FLIP_PENALTY * (flipped/faces + UV overlap)); ties as
    in rank_key. Overlap counts only above OVERLAP_LIMIT (rasterisation noise is not a defect),
    and only under the "unique" rule (OVERLAP_RULES), which the result names."""
    if rule not in OVERLAP_RULES:
        raise ValueError(f"overlap rule must be one of {', '.join(OVERLAP_RULES)}, got {rule!r}")
    scored = []
    for method, metrics in results.items():
        l2 = lookup(metrics, ("l2_stretch",))
        if l2 is None:
            continue
        flips = lookup(metrics, ("flipped_faces",)) or 0.0
        faces = lookup(metrics, ("faces",)) or 0.0
        frac = flips / faces if faces > 0 else 0.0
        overlap = lookup(metrics, ("uv_overlap",)) or 0.0
        overlap = overlap if overlap > OVERLAP_LIMIT and rule == "unique" else 0.0
        score = l2 * (1.0 + FLIP_PENALTY * (frac + overlap))
        idx = order.index(method) if method in order else len(order)
        scored.append(((score, *rank_key(metrics, ("l2_stretch",), idx)[1:]), method, l2, int(flips), frac, overlap))
    if not scored:
        return {"method": None, "score": None, "reason": "no method gave a finite L2 stretch", "overlap_rule": rule}
    scored.sort(key=lambda s: s[0])
    key, method, l2, flips, frac, overlap = scored[0]
    faults = ([f"{flips} flipped faces ({frac:.1%})"] if flips else []) + ([f"UV overlap {overlap:.0%}"] if overlap else [])
    if faults:
        reason = f"lowest penalised L2 stretch: {l2:.4g} with {' and '.join(faults)}, score {key[0]:.4g}"
    elif rule == "tiling":
        reason = f"lowest L2 stretch ({l2:.4g}), no flipped faces; UV overlap not counted: the pack tiles"
    else:
        reason = f"lowest L2 stretch ({l2:.4g}), no flipped faces, no UV overlap"
    return {"method": method, "score": float(key[0]), "reason": reason, "overlap_rule": rule}


