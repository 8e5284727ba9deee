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
    In-place ufuncs keep the temporaries few; the operation order is that of the formulas.
    """
    t = np.empty_like(e[0])
    x1 = np.multiply(e[0], e[0])
    x1 += np.multiply(e[1], e[1], out=t)
    x1 += np.multiply(e[2], e[2], out=t)
    np.sqrt(x1, out=x1)
    twice_area = np.zeros_like(x1)
    c = np.empty_like(x1)
    for i, j in ((1, 2), (2, 0), (0, 1)):  # cross product components c_x, c_y, c_z
        np.multiply(e[i], f[j], out=c)
        c -= np.multiply(e[j], f[i], out=t)
        twice_area += np.multiply(c, c, out=c)
    np.sqrt(twice_area, out=twice_area)
    safe = np.where(x1 > 0, x1, 1.0)
    x2 = np.multiply(e[0], f[0], out=c)
    x2 += np.multiply(e[1], f[1], out=t)
    x2 += np.multiply(e[2], f[2], out=t)
    x2 /= safe
    y2 = np.divide(twice_area, safe, out=t)
    return FaceFrames(x1, x2, y2, np.multiply(twice_area, 0.5, out=twice_area))


def jacobians(frames: FaceFrames, d1: np.ndarray, d2: np.ndarray) -> Jacobians:
    """Solve J [q1 q2] = [d1 d2] for J; d1 = uv1 - uv0 and d2 = uv2 - uv0 are (2, F)."""
    x1 = np.where(frames.x1 > 0, frames.x1, 1.0)
    y2 = np.where(frames.y2 > 0, frames.y2, 1.0)
    # Q^-1 = [[1/x1, -x2/(x1 y2)], [0, 1/y2]] because Q is upper triangular
    r = np.divide(frames.x2, x1)
    a = np.divide(d1[0], x1)
    c = np.divide(d1[1], x1, out=x1)
    b = np.multiply(r, d1[0])
    np.subtract(d2[0], b, out=b)
    b /= y2
    d = np.multiply(r, d1[1], out=r)
    np.subtract(d2[1], d, out=d)
    d /= y2
    return Jacobians(a, b, c, d)


def sigma1(j: Jacobians) -> np.ndarray:
    """The larger singular value alone, by the same formula as `singular_values`."""
    t = np.add(j.a, j.d)
    t *= 0.5
    s1 = np.multiply(t, t, out=t)  # E^2
    u = np.subtract(j.c, j.b)
    u *= 0.5
    s1 += np.multiply(u, u, out=u)  # + H^2
    np.sqrt(s1, out=s1)
    np.subtract(j.a, j.d, out=u)
    u *= 0.5
    v = np.multiply(u, u, out=u)  # F^2
    w = np.add(j.c, j.b)
    w *= 0.5
    v += np.multiply(w, w, out=w)  # + G^2
    s1 += np.sqrt(v, out=v)
    return s1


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
