"""Gutters: every texel outside every chart takes the value of its nearest chart texel.

That is repeated dilation run to the end (each step copies the nearest covered neighbour one
texel further out), computed in one Euclidean distance transform (scipy.ndimage) whose nearest-
texel indices serve every map: mip levels then average each chart with its own extension, never
with black or, until the midline between two charts, with a neighbour (docs/transfer.md).
"""

from __future__ import annotations

import numpy as np


def nearest_covered(covered: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(rows, cols) of the nearest covered texel of every texel; None when nothing is covered."""
    from scipy.ndimage import distance_transform_edt

    if not covered.any():
        return None
    rows, cols = distance_transform_edt(~covered, return_distances=False, return_indices=True)
    return rows, cols


def fill(values: np.ndarray, covered: np.ndarray, nearest: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """``values`` (H, W, C) with every uncovered texel replaced by its nearest covered one."""
    if nearest is None:
        return values
    out = values[nearest[0], nearest[1]]
    out[covered] = values[covered]
    return out


def mip(values: np.ndarray, level: int) -> np.ndarray:
    """Box-filtered mip ``level`` (what a GPU's generated mip chain holds for a power of two)."""
    out = values.astype(np.float64)
    for _ in range(level):
        h, w = out.shape[0] // 2 * 2, out.shape[1] // 2 * 2
        out = out[:h, :w]
        out = 0.25 * (out[0::2, 0::2] + out[1::2, 0::2] + out[0::2, 1::2] + out[1::2, 1::2])
    return out
