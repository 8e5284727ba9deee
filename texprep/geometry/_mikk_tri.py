"""MikkTSpace steps 1-3: weld by value, mark degenerate triangles, per-triangle frames (InitTriInfo).

Per-corner arrays are component-major, (xyz, corner, face), so every operation runs on
contiguous rows of length F.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from texprep.geometry.rows import all_distinct, group_rows

FLT_MIN = np.float32(np.finfo(np.float32).tiny)  # MikkTSpace's NotZero(x) is |x| > FLT_MIN


def weld_ids(cols: np.ndarray) -> np.ndarray:
    """Id per vertex of float32 attribute rows cols (k, N), equal iff all k values compare
    equal (as C's ==): the index of the first vertex with the same values."""
    cols = np.asarray(cols, dtype=np.float32) + np.float32(0.0)  # -0.0 becomes +0.0
    words = cols.view(np.uint32)
    if all_distinct(*words):  # the usual case: every vertex is its own id
        return np.arange(cols.shape[1], dtype=np.int64)
    groups = group_rows(*words, first=True)
    return groups.first[groups.ids]


def dot32(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x*x + y*y + z*z over the first axis, in C's order and float32 (wasm has no FMA)."""
    out = a[0] * b[0]
    out += a[1] * b[1]
    out += a[2] * b[2]
    return out


@dataclass(frozen=True)
class TriInfo:
    """What MikkTSpace knows per triangle after InitTriInfo (flags as boolean arrays)."""

    good: np.ndarray  # (F,) not position-degenerate (MARK_DEGENERATE unset)
    any: np.ndarray  # (F,) GROUP_WITH_ANY: zero UV area or zero derivative (good triangles only)
    orient: np.ndarray  # (F,) ORIENT_PRESERVING: signed UV area > 0
    os: np.ndarray  # (3, F) float32 unit dP/du (zero for "any" triangles)
    d1: np.ndarray  # (3, F) float32 p1 - p0
    d2: np.ndarray  # (3, F) float32 p2 - p0


def _same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    s = a[0] == b[0]
    s &= a[1] == b[1]
    s &= a[2] == b[2]
    return s


def tri_info(p: np.ndarray, t: np.ndarray) -> TriInfo:
    """Per-triangle data from positions p (3, 3, F) and uvs t (2, 3, F), float32 like the C code."""
    bad = _same(p[:, 0], p[:, 1])
    bad |= _same(p[:, 0], p[:, 2])
    bad |= _same(p[:, 1], p[:, 2])
    good = ~bad
    t21 = t[:, 1] - t[:, 0]
    t31 = t[:, 2] - t[:, 0]
    d1 = p[:, 1] - p[:, 0]
    d2 = p[:, 2] - p[:, 0]
    area = t21[0] * t31[1]
    area -= t21[1] * t31[0]  # float32 so its sign and zero match C
    vos = t31[1] * d1
    vos -= t21[1] * d2  # eq 18: area * dP/du
    vot = t21[0] * d2
    vot -= t31[0] * d1  # eq 19: area * dP/dv
    orient = area > 0
    abs_area = np.abs(area)
    nz_area = abs_area > FLT_MIN
    len_s = np.sqrt(dot32(vos, vos))
    len_t = np.sqrt(dot32(vot, vot))
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = nz_area & (len_s / abs_area > FLT_MIN) & (len_t / abs_area > FLT_MIN)
        scale = np.where(nz_area & (len_s > FLT_MIN), np.where(orient, 1, -1) / len_s, 0)
    vos *= scale.astype(np.float32)
    return TriInfo(good=good, any=~ok & good, orient=orient, os=vos, d1=d1, d2=d2)
