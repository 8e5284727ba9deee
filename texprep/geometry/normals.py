"""Face and smooth vertex normals: the one area-weighted normal of every stage (docs/loading.md)."""

from __future__ import annotations

import numpy as np

NORMAL_BLOCK = 1 << 14  # faces per block of face_normals (elementwise: the same bits in any block)


def face_normals(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted (unnormalised: length = 2 x area) face normals, (3, F) component-major.

    Gathering one coordinate at a time from contiguous columns beats ``np.cross`` on (F, 3)
    rows (the same bits: (b - a) x (c - a) as validate.corner_cross writes it).
    """
    pt = np.ascontiguousarray(pos.T)
    ft = np.ascontiguousarray(faces.T)
    out = np.empty((3, len(ft[0])), dtype=np.result_type(pt.dtype, np.float32))
    for lo in range(0, len(ft[0]), NORMAL_BLOCK):  # blocks: the temporaries stay in cache
        f = ft[:, lo : lo + NORMAL_BLOCK]
        p0 = [pt[c].take(f[0]) for c in range(3)]
        e1 = [pt[c].take(f[1]) - p0[c] for c in range(3)]
        e2 = [pt[c].take(f[2]) - p0[c] for c in range(3)]
        o = out[:, lo : lo + NORMAL_BLOCK]
        np.subtract(e1[1] * e2[2], e1[2] * e2[1], out=o[0])
        np.subtract(e1[2] * e2[0], e1[0] * e2[2], out=o[1])
        np.subtract(e1[0] * e2[1], e1[1] * e2[0], out=o[2])
    return out


def smooth_normals(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals (the sum of the face cross products at each vertex);
    +Z where none is defined (a lone vertex, a zero or non-finite sum)."""
    top = float(np.abs(pos).max()) if len(pos) else 0.0
    if top > 1e100 or 0 < top < 1e-100:  # normals ignore scale: keep the cross products finite
        pos = pos / top
    fn = face_normals(pos, faces)
    corners = faces.ravel()  # face-major: each vertex's sum runs in face order
    acc = [np.bincount(corners, np.repeat(fn[c], 3), minlength=len(pos)) for c in range(3)]
    length = np.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])  # np.linalg.norm's bits
    ok = np.isfinite(length) & (length > 1e-300)
    if not ok.all():
        length[~ok] = 1.0
    out = np.empty((len(pos), 3))
    for c in range(3):
        np.divide(acc[c], length, out=out[:, c])
    if not ok.all():
        out[~ok] = (0.0, 0.0, 1.0)
    return out
