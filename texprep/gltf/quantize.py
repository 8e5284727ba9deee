"""KHR_mesh_quantization: vertex attributes as small integers, each with its error measured.

- positions: SHORT VEC3 (not normalized, padded to 8 bytes) on a uniform grid, q = round((p - c) / step), with the
  node's translation c and scale ``step`` (one step for all axes, so normals need no fix-up);
- normals: normalized BYTE VEC3 padded to 4 bytes (the extension needs 4-byte strides);
- tangents: normalized BYTE VEC4 (w exactly +-127, i.e. +-1);
- texcoords: normalized UNSIGNED_SHORT over their bounding box; the box goes into every
  texture's KHR_texture_transform (offset, scale), so tile-space UVs outside [0, 1] work.

docs/gltf.md gives the formulas and the bounds the tests hold these to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SHORT_MAX = 32767
BYTE_MAX = 127
USHORT_MAX = 65535
# worst case |error| / largest extent: sqrt(3) half-steps of E / (2 * 32767)
POSITION_BOUND = np.sqrt(3.0) / (4.0 * SHORT_MAX)
NORMAL_BOUND_DEG = 0.5  # int8 rounding moves a unit vector by at most sqrt(3) / 254 rad = 0.39 deg
UV_BOUND_TEXELS = 0.25  # above this (UVs spanning > 32768 texels) TEXCOORD_0 stays float


def column_range(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column (min, max); one strided column at a time is ~20x faster than axis=0 on (n, 3)."""
    return (np.array([a[:, k].min() for k in range(a.shape[1])]),
            np.array([a[:, k].max() for k in range(a.shape[1])]))


@dataclass(frozen=True)
class Positions:
    data: np.ndarray  # (n, 4) <i2: xyz and a zero pad (vertex attributes are 4-byte aligned)
    translation: tuple[float, float, float]
    step: float  # node scale: model units per integer step
    max_error: float  # model units, measured
    extent: float  # largest side of the bounding box


def positions(p: np.ndarray) -> Positions:
    """Positions on a uniform SHORT grid centred on the bounding box (node translation + scale)."""
    p = np.asarray(p, np.float64)
    lo, hi = column_range(p)
    centre = (lo + hi) / 2.0
    extent = float((hi - lo).max())
    step = extent / (2 * SHORT_MAX) if extent > 0 else 1.0
    q = np.rint((p - centre) / step)
    np.clip(q, -SHORT_MAX, SHORT_MAX, out=q)
    data = np.zeros((len(q), 4), "<i2")
    data[:, :3] = q
    d = q * step + centre - p
    err = float(np.sqrt(np.einsum("ij,ij->i", d, d).max()))
    return Positions(data, tuple(float(c) for c in centre), step, err, extent)


def unit_bytes(v: np.ndarray, pad: bool) -> tuple[np.ndarray, float]:
    """Unit vectors (n, 3) as normalized BYTE, (n, 4) with a zero pad byte if ``pad``; max angle (deg)."""
    q = np.rint(np.asarray(v, np.float32) * np.float32(BYTE_MAX))  # exact in float32: |q| <= 127
    np.clip(q, -BYTE_MAX, BYTE_MAX, out=q)
    out = np.zeros((len(q), 4 if pad else 3), "i1")
    out[:, :3] = q
    return out, max_angle_deg(v, q)


def tangent_bytes(t: np.ndarray) -> tuple[np.ndarray, float]:
    """Tangents (n, 4), xyz unit and w = +-1, as normalized BYTE VEC4; max xyz angle (deg)."""
    xyz, err = unit_bytes(t[:, :3], pad=True)
    xyz[:, 3] = np.where(t[:, 3] < 0, -BYTE_MAX, BYTE_MAX)
    return xyz, err


def max_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Largest angle between matching rows of a and b (any lengths), in degrees."""
    if not len(a):
        return 0.0
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    ab = np.einsum("ij,ij->i", a, b)
    cos = ab / np.sqrt(np.maximum(np.einsum("ij,ij->i", a, a) * np.einsum("ij,ij->i", b, b), 1e-300))
    return float(np.degrees(np.arccos(np.clip(cos.min(), -1.0, 1.0))))  # the largest angle has the least cos


@dataclass(frozen=True)
class Texcoords:
    data: np.ndarray  # (n, 2) <u2, normalized
    offset: tuple[float, float]  # KHR_texture_transform offset (glTF UV space)
    scale: tuple[float, float]
    max_error: tuple[float, float]  # per axis, in UV units (tiles), measured


def texcoords(uv: np.ndarray) -> Texcoords:
    """glTF-space UVs (top-left origin) as normalized UNSIGNED_SHORT over their bounding box."""
    uv = np.asarray(uv, np.float64)
    lo, hi = column_range(uv)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = np.rint((uv - lo) / span * USHORT_MAX)
    np.clip(q, 0, USHORT_MAX, out=q)
    err = np.array([np.abs(lo[k] + span[k] * (q[:, k] / USHORT_MAX) - uv[:, k]).max() for k in range(2)])
    return Texcoords(q.astype("<u2"), (float(lo[0]), float(lo[1])), (float(span[0]), float(span[1])),
                     (float(err[0]), float(err[1])))
