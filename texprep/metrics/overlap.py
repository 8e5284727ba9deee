"""UV overlap: the fraction of the covered UV area that more than one triangle covers.

Triangles are rasterised at pixel centres on a grid over the layout's bounding box, in exact
integer (fixed-point) arithmetic with a consistent edge tie rule, so two triangles that share
an edge never both claim a pixel on it: a layout without overlaps measures exactly 0.
Definition and limits in docs/report.md.
"""

from __future__ import annotations

import numpy as np

RESOLUTION = 512  # pixels along the longer side of the UV bounding box
_SUB = 16  # fixed-point sub-steps per pixel (vertices snap to 1/16 pixel)
_CHUNK = 4_000_000  # pixel tests per batch, bounds memory on huge or sliver-heavy layouts


def coverage(uv: np.ndarray, indices: np.ndarray, resolution: int = RESOLUTION) -> np.ndarray:
    """How many triangles cover each pixel centre of a grid over the UV bounding box (2D ints)."""
    uv = np.asarray(uv, dtype=np.float64)
    idx = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    if not len(idx):
        return np.zeros((1, 1), dtype=np.int64)
    tri = uv[idx]  # (F, 3, 2)
    lo = tri.reshape(-1, 2).min(axis=0)
    extent = float((tri.reshape(-1, 2).max(axis=0) - lo).max())
    if not extent > 0:
        return np.zeros((1, 1), dtype=np.int64)
    span = (tri.reshape(-1, 2).max(axis=0) - lo) / extent
    w, h = (max(1, int(np.ceil(s * resolution))) for s in span)
    scale = resolution * _SUB / extent
    q = np.rint((tri - lo) * scale).astype(np.int64)  # fixed point: exact edge tests below
    ax, ay, bx, by, cx, cy = q[:, 0, 0], q[:, 0, 1], q[:, 1, 0], q[:, 1, 1], q[:, 2, 0], q[:, 2, 1]
    area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    cw = area2 < 0  # make every triangle counter-clockwise so "inside" is one sign
    bx, cx = np.where(cw, cx, bx), np.where(cw, bx, cx)
    by, cy = np.where(cw, cy, by), np.where(cw, by, cy)
    keep = area2 != 0
    xs = np.stack([ax, bx, cx], axis=1)[keep]
    ys = np.stack([ay, by, cy], axis=1)[keep]
    half = _SUB // 2  # pixel i's centre is at i * _SUB + half
    x0 = np.clip(-(-(xs.min(axis=1) - half) // _SUB), 0, w - 1)
    x1 = np.clip((xs.max(axis=1) - half) // _SUB, -1, w - 1)
    y0 = np.clip(-(-(ys.min(axis=1) - half) // _SUB), 0, h - 1)
    y1 = np.clip((ys.max(axis=1) - half) // _SUB, -1, h - 1)
    bw = np.maximum(x1 - x0 + 1, 0)
    n_px = bw * np.maximum(y1 - y0 + 1, 0)
    counts = np.zeros(w * h, dtype=np.int64)
    ends = np.cumsum(n_px)
    start = 0
    while start < len(n_px):
        base = ends[start - 1] if start else 0
        stop = max(int(np.searchsorted(ends, base + _CHUNK, side="right")), start + 1)
        sel = np.arange(start, stop)
        reps = n_px[sel]
        t = np.repeat(sel, reps)
        off = np.arange(int(reps.sum())) - np.repeat(np.cumsum(reps) - reps, reps)
        px = x0[t] + off % bw[t]
        py = y0[t] + off // bw[t]
        inside = _inside(xs[t], ys[t], px * _SUB + half, py * _SUB + half)
        counts += np.bincount((py * w + px)[inside], minlength=w * h)
        start = stop
    return counts.reshape(h, w)


def _inside(xs: np.ndarray, ys: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Pixel centres strictly inside a CCW triangle, or on an edge that owns its points."""
    ok = np.ones(len(px), dtype=bool)
    for i in range(3):
        ax, ay, bx, by = xs[:, i], ys[:, i], xs[:, (i + 1) % 3], ys[:, (i + 1) % 3]
        dx, dy = bx - ax, by - ay
        e = dx * (py - ay) - dy * (px - ax)
        owns = (dy < 0) | ((dy == 0) & (dx > 0))  # the reversed edge of a neighbour never owns
        ok &= (e > 0) | ((e == 0) & owns)
    return ok


def uv_overlap(uv: np.ndarray, indices: np.ndarray, resolution: int = RESOLUTION) -> float | None:
    """Area covered by two or more triangles / area covered at all (0 = no overlap; None: empty)."""
    cov = coverage(uv, indices, resolution)
    covered = int(np.count_nonzero(cov))
    return None if covered == 0 else float(np.count_nonzero(cov > 1)) / covered
