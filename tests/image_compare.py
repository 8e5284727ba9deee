"""Picture agreement for the viewer tests: SSIM (Wang et al. 2004) and mean absolute difference.

No image library in the test extra computes SSIM, so it is written here on scipy: an 11-tap
Gaussian window (sigma 1.5), K1 0.01, K2 0.03, L 255, on the luma (BT.601) of uint8 RGB pictures,
averaged over the picture (the definition skimage's structural_similarity uses with
gaussian_weights=True).
"""

from __future__ import annotations

import numpy as np


def luma(img: np.ndarray) -> np.ndarray:
    img = np.asarray(img, np.float64)
    return img[..., 0] * 0.299 + img[..., 1] * 0.587 + img[..., 2] * 0.114


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.ndimage import gaussian_filter

    x, y = luma(a), luma(b)
    blur = lambda z: gaussian_filter(z, 1.5, truncate=3.5)  # noqa: E731  (11 taps)
    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    return float(s.mean())


def mean_abs_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per channel, in 0..255 units."""
    return np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)).mean(axis=(0, 1))
