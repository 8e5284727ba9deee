"""Per-face Jacobians of the 3D -> UV map and their singular values, all vectorised.

Each triangle gets an orthonormal 2D frame (x along edge p0->p1, y in the triangle plane), so
its vertices have local coordinates (0, 0), (x1, 0), (x2, y2) with y2 >= 0. The affine map
taking them to the UV corners has the constant Jacobian J = D Q^-1 (docs/metrics.md).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class FaceFrames(NamedTuple):
    """Local 2D coordinates of every triangle: q0 = (0, 0), q1 = (x1, 0), q2 = (x2, y2)."""

    x1: np.ndarray
    x2: np.ndarray
    y2: np.ndarray
    area: np.ndarray  # 3D area = x1 * y2 / 2


class Jacobians(NamedTuple):
    """J = [[a, b], [c, d]] per face, d(u, v) / d(x, y) in the face's frame."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray


def face_frames(e: np.ndarray, f: np.ndarray) -> FaceFrames:
    """Frame coordinates from edge vectors e = p1 - p0 and f = p2 - p0, each (3, F).

    Component-major (3, F) input keeps every row contiguous, which is what makes this fast.
    Zero-length edges give x1 = 0 (the caller masks those faces as degenerate).
    """
    x1 = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    cx = e[1] * f[2] - e[2] * f[1]
    cy = e[2] * f[0] - e[0] * f[2]
    cz = e[0] * f[1] - e[1] * f[0]
    twice_area = np.sqrt(cx * cx + cy * cy + cz * cz)
    safe = np.where(x1 > 0, x1, 1.0)
    x2 = (e[0] * f[0] + e[1] * f[1] + e[2] * f[2]) / safe
    y2 = twice_area / safe
    return FaceFrames(x1, x2, y2, 0.5 * twice_area)


def jacobians(frames: FaceFrames, d1: np.ndarray, d2: np.ndarray) -> Jacobians:
    """Solve J [q1 q2] = [d1 d2] for J; d1 = uv1 - uv0 and d2 = uv2 - uv0 are (2, F)."""
    x1 = np.where(frames.x1 > 0, frames.x1, 1.0)
    y2 = np.where(frames.y2 > 0, frames.y2, 1.0)
    # Q^-1 = [[1/x1, -x2/(x1 y2)], [0, 1/y2]] because Q is upper triangular
    r = frames.x2 / x1
    a = d1[0] / x1
    c = d1[1] / x1
    b = (d2[0] - r * d1[0]) / y2
    d = (d2[1] - r * d1[1]) / y2
    return Jacobians(a, b, c, d)


def singular_values(j: Jacobians) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form 2x2 SVD: sigma1 = Q + R, sigma2 = |det| / sigma1 (no cancellation)."""
    e = 0.5 * (j.a + j.d)
    f = 0.5 * (j.a - j.d)
    g = 0.5 * (j.c + j.b)
    h = 0.5 * (j.c - j.b)
    s1 = np.sqrt(e * e + h * h) + np.sqrt(f * f + g * g)
    det = np.abs(j.a * j.d - j.b * j.c)
    s2 = np.divide(det, s1, out=np.zeros_like(s1), where=s1 > 0)
    return s1, np.minimum(s2, s1)
