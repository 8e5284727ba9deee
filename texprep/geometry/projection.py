"""Analytic UV projections (spherical, cylindrical, box) in tiles of a tiling texture.

Formulas, seam and pole rules, the scale rule and the auto axis: docs/projections.md.
"""

from __future__ import annotations

import numpy as np

from texprep.geometry.seams import weld_changed, weld_flat
from texprep.geometry.validate import corner_cross, face_cross_t
from texprep.types import Mesh, UVLayout

TWO_PI = 2.0 * np.pi
# a vertex this close to the axis (relative to the mean radius) has no longitude: a pole
POLE_REL = 1e-6
# cylindrical caps: faces whose normal is within this angle of the axis
CAP_ANGLE_DEG = 30.0
# auto axis: the principal axis must beat the runner-up variance by this factor, else +Y
AUTO_DOMINANCE = 1.05
# auto axis, surface of revolution: the smallest eigenvalue of the normal-line moment matrix
# (docs/projections.md) must be below this fraction of the middle one...
REVOLUTION_RATIO = 0.1
# ...and the middle one above this fraction of sum a |c_f - c|^2 (a sphere's normals all meet
# its centre: every axis fits, none is found)
REVOLUTION_MIN = 1e-3
# auto axis: a principal axis within this many degrees of a world axis snaps to it
AUTO_SNAP_DEG = 1.0
_AXES = {"x": 0, "y": 1, "z": 2}
# "front" (longitude 0) per up axis: +Z for X and Y up (glTF front), -Y for Z up (Blender)
_FRONT = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def principal_axis(mesh: Mesh) -> np.ndarray:
    """The axis ``axis='auto'`` picks for this mesh (see docs/projections.md)."""
    pos_t, idx_t = _transposed(mesh)
    return _auto_axis(pos_t, idx_t, face_cross_t(pos_t, idx_t))[0]


def revolution_axis(mesh: Mesh) -> tuple[np.ndarray, np.ndarray] | None:
    """(axis, a point on it) if ``mesh`` is a surface of revolution, else None (see docs)."""
    pos_t, idx_t = _transposed(mesh)
    return _revolution_axis(pos_t, idx_t, face_cross_t(pos_t, idx_t))


def _auto_axis(pos_t, idx_t, cross, corners=None) -> tuple[np.ndarray, np.ndarray | None]:
    """The axis of revolution when there is one (with a point on it), else the principal axis.

    ``corners``: _corners(pos_t, idx_t) when the caller has them (both fits read them).
    """
    corners = _corners(pos_t, idx_t) if corners is None else corners
    found = _revolution_axis(pos_t, idx_t, cross, corners)
    if found is not None:
        return _snap(found[0]), found[1]
    return _principal_axis(pos_t, idx_t, cross, corners), None


def _corners(pos_t: np.ndarray, idx_t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (3, F) positions of corners 0, 1 and 2 of every face, gathered once for every fit.

    Fancy indexing, not np.take: BLAS sums the fits' matmuls in an order that depends on the
    memory layout, and fancy indexing's (F, 3) layout is the one the axes were always fitted on
    (np.take's (3, F) rows change their last bits).
    """
    return tuple(pos_t[:, i] for i in idx_t)


def _revolution_axis(pos_t, idx_t, cross, corners=None) -> tuple[np.ndarray, np.ndarray] | None:
    """Every normal line of a surface of revolution meets its axis (cap normals run parallel).

    With c the area centroid (on the axis by symmetry), n_f the unit normal and d_f = c_f - c
    the face centroid's offset, that is a . (n_f x d_f) = 0 for all f: the axis is the
    eigenvector of the smallest eigenvalue of M = sum a_f m_f m_f^T, m_f = n_f x d_f.
    """
    twice = np.sqrt((cross * cross).sum(axis=0))
    total = twice.sum()
    if not total > 0:
        return None
    n = np.divide(cross, twice, out=np.zeros_like(cross), where=twice > 0)
    a, b, e = _corners(pos_t, idx_t) if corners is None else corners
    f = (a + b + e) / 3.0
    c = (f @ twice) / total
    d = f - c[:, None]
    m = np.cross(n, d, axis=0)
    moment = (m * twice) @ m.T
    spread = float(((d * d).sum(axis=0)) @ twice)
    ev, vec = np.linalg.eigh(moment)
    if not (ev[1] > REVOLUTION_MIN * spread and ev[0] <= REVOLUTION_RATIO * ev[1]):
        return None
    return vec[:, 0], c


def _snap(axis: np.ndarray) -> np.ndarray:
    """Within AUTO_SNAP_DEG of a world axis: that axis; oriented to its largest component."""
    k = int(np.argmax(np.abs(axis)))
    if np.abs(axis[k]) >= np.cos(np.radians(AUTO_SNAP_DEG)):
        axis = np.eye(3)[k]
    return axis * np.sign(axis[k]) + 0.0  # + 0.0 clears negative zeros


def _transposed(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    # (3, N) and (3, F) layouts keep every per-corner array contiguous: much faster at 1M faces
    return np.ascontiguousarray(mesh.positions.T), np.ascontiguousarray(mesh.indices.T)


def _principal_axis(pos_t: np.ndarray, idx_t: np.ndarray, cross: np.ndarray, corners=None) -> np.ndarray:
    """Largest-variance axis of the surface (area-weighted, exact per-triangle moments)."""
    area = 0.5 * np.sqrt((cross * cross).sum(axis=0))
    total = area.sum()
    if total <= 0:
        return np.array([0.0, 1.0, 0.0])
    a, b, c = _corners(pos_t, idx_t) if corners is None else corners
    s = a + b + c
    mean = (s @ area) / (3.0 * total)
    # E[x x^T] over a triangle = (sum_i v_i v_i^T + s s^T) / 12 with s = v0 + v1 + v2
    second = sum((p * area) @ p.T for p in (a, b, c, s))
    cov = second / (12.0 * total) - np.outer(mean, mean)
    ev, vec = np.linalg.eigh(cov)
    if ev[2] < AUTO_DOMINANCE * ev[1]:
        return np.array([0.0, 1.0, 0.0])
    return _snap(vec[:, 2])


def axis_frame(axis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(up, right, front) right-handed with right x up = front; up oriented to +X/+Y/+Z."""
    if isinstance(axis, str):
        if axis.lower() not in _AXES:
            raise ValueError(f"axis must be 'auto', 'x', 'y', 'z' or a 3-vector, got {axis!r}")
        a = np.eye(3)[_AXES[axis.lower()]]
    else:
        a = np.asarray(axis, np.float64).reshape(3)
        if not np.isfinite(a).all() or np.linalg.norm(a) == 0:
            raise ValueError(f"axis must be a non-zero finite vector, got {axis!r}")
        a = a / np.linalg.norm(a)
    k = int(np.argmax(np.abs(a)))
    a = a * np.sign(a[k]) + 0.0
    f = _FRONT[k] - (_FRONT[k] @ a) * a
    f /= np.linalg.norm(f)
    return a, np.cross(a, f), f


def _check_scale(tile_size: float, repeat: float | None) -> None:
    if not np.isfinite(tile_size) or tile_size <= 0:
        raise ValueError(f"tile_size must be a positive number, got {tile_size!r}")
    if repeat is not None and (not np.isfinite(repeat) or repeat <= 0):
        raise ValueError(f"repeat must be a positive number, got {repeat!r}")


# scale and auto-axis estimates read at most this many faces (every k-th one) for speed
SAMPLE_FACES = 1 << 18


class _Frame:
    """Mesh in the projection frame: per-vertex height h along the axis and (x, y) across."""

    def __init__(self, mesh: Mesh, center, axis) -> None:
        self.pos_t, self.idx_t = _transposed(mesh)
        self.n_faces = mesh.n_faces
        self.src = self.idx_t.ravel()
        self.counts = np.bincount(self.src, minlength=mesh.n_vertices)
        self.used = self.counts > 0
        step = max(1, -(-mesh.n_faces // SAMPLE_FACES))
        self.sample = np.ascontiguousarray(self.idx_t[:, ::step])  # contiguous: faster gathers
        corners = _corners(self.pos_t, self.sample)
        self.sample_cross = corner_cross(*corners)
        on_axis = None
        if isinstance(axis, str) and axis == "auto":
            axis, on_axis = _auto_axis(self.pos_t, self.sample, self.sample_cross, corners)
        del corners
        self.axis, right, front = axis_frame(axis)
        self.center = self._center(center)
        if center is None and on_axis is not None:
            # the bounding-box centre moved onto the found axis (it is off it when tilted)
            self.center = on_axis + ((self.center - on_axis) @ self.axis) * self.axis
        d = self.pos_t - self.center[:, None]
        self.h, self.x, self.y = self.axis @ d, right @ d, front @ d
        self.rho = np.hypot(self.x, self.y)

    def _center(self, center) -> np.ndarray:
        if center is not None:
            c = np.asarray(center, np.float64).reshape(3)
            if not np.isfinite(c).all():
                raise ValueError(f"center must be finite, got {center!r}")
            return c
        # every vertex used (the usual case) or none: the whole array, no masked copy
        p = self.pos_t if self.used.all() or not self.used.any() else self.pos_t[:, self.used]
        return 0.5 * (p.min(axis=1) + p.max(axis=1))

    def surface_mean(self, per_vertex: np.ndarray, weight: np.ndarray | None = None) -> float:
        """Area-weighted mean over the surface of a per-vertex value (times a face weight)."""
        i = self.sample
        per_face = (per_vertex[i[0]] + per_vertex[i[1]] + per_vertex[i[2]]) / 3.0
        w = np.sqrt((self.sample_cross**2).sum(axis=0))
        w = w if weight is None else w * weight
        total = w.sum()
        if total > 0:
            return float(per_face @ w / total)
        value = float(per_vertex[self.used].mean()) if self.used.any() else 0.0
        return value if value > 0 else 1.0

    def flat(self, faces: np.ndarray) -> np.ndarray:
        """Flat corner ids (corner k of face f is k * F + f) of all corners of ``faces``."""
        return (np.arange(3)[:, None] * self.n_faces + faces).ravel()


def _wrap(x: np.ndarray) -> np.ndarray:
    return x - TWO_PI * np.round(x / TWO_PI)


def _seam_corners(fr: _Frame, lon: np.ndarray, pole: np.ndarray, faces: np.ndarray | None):
    """The corners whose longitude the seam and pole rules change (see docs/projections.md).

    Returns flat corner ids, their new longitudes, whether each is a pole corner, and stats.
    Only faces spanning more than pi in longitude or touching a pole are looked at.
    """
    idx_t = fr.idx_t if faces is None else fr.idx_t[:, faces]
    faces = np.arange(idx_t.shape[1]) if faces is None else faces
    lc = np.take(lon, idx_t)
    span = np.maximum(np.maximum(lc[0], lc[1]), lc[2]) - np.minimum(np.minimum(lc[0], lc[1]), lc[2])
    look = span > np.pi - 1e-9
    if pole.any():
        pc = np.take(pole, idx_t)
        look |= pc[0] | pc[1] | pc[2]
    work = np.flatnonzero(look)
    lw = lc[:, work]
    pw = np.take(pole, idx_t[:, work])
    # a face the axis passes through winds once around it: its nearest corner acts as a pole
    turn = _wrap(lw[1] - lw[0]) + _wrap(lw[2] - lw[1]) + _wrap(lw[0] - lw[2])
    pierced = np.flatnonzero(~pw.any(axis=0) & (np.abs(turn) > np.pi))
    pw[np.argmin(fr.rho[idx_t[:, work[pierced]]], axis=0), pierced] = True

    lo = np.where(pw, np.inf, lw).min(axis=0)
    hi = np.where(pw, -np.inf, lw).max(axis=0)
    seam = hi - lo > np.pi
    shift = seam & (lw < 0) & ~pw
    lw = lw + TWO_PI * shift
    # a pole corner takes the mean longitude of its face's other corners (no sliver fan)
    n_other = 3 - pw.sum(axis=0)
    mean = np.where(pw, 0.0, lw).sum(axis=0) / np.maximum(n_other, 1)
    lw = np.where(pw, mean, lw)

    changed = shift | pw
    flat = (np.arange(3)[:, None] * fr.n_faces + faces[work])[changed]
    stats = {"seam_faces": int(seam.sum()), "pierced_faces": int(len(pierced))}
    return flat, lw[changed], pw[changed], stats


def _layout(fr: _Frame, uv, out, vmap, n_pole, changed, shifted, method, chart, extra):
    """Wrap up a projection; ``changed`` are all re-mapped corners, ``shifted`` the seam ones."""
    # a seam vertex is an extra copy; a vertex whose every corner shifted just moved
    kept = fr.counts > np.bincount(fr.src[changed], minlength=len(fr.counts))
    ids = np.unique(out[shifted])
    stats = {
        "seam_vertices": int(kept[vmap[ids]].sum()),
        "pole_vertices": int(n_pole),
        "n_split_vertices": int(len(uv) - fr.used.sum()),
        "n_source_vertices": int(len(fr.used)),
        **extra,
    }
    for fresh in (uv, vmap, chart):  # ours alone: read-only, UVLayout keeps them without a copy
        fresh.setflags(write=False)
    return UVLayout(uv, out.reshape(3, -1).T, vmap, method, chart, stats)


def spherical(
    mesh: Mesh,
    *,
    center=None,
    axis="auto",
    tile_size: float = 1.0,
    repeat: float | None = None,
) -> UVLayout:
    """Equirectangular map about ``center`` (bounding-box centre): u = longitude, v = latitude.

    One tile covers ``tile_size`` world units at the mean radius R (u spans 2 pi R / tile_size,
    v spans pi R / tile_size); ``repeat=N`` instead makes u span exactly N tiles around and
    scales v by the same factor.
    """
    _check_scale(tile_size, repeat)
    fr = _Frame(mesh, center, axis)
    radius = fr.surface_mean(np.hypot(fr.rho, fr.h))
    scale = repeat / (TWO_PI * radius) if repeat else 1.0 / tile_size  # tiles per world unit
    k = radius * scale

    lon = np.arctan2(fr.x, fr.y)
    base = np.stack([(lon + np.pi) * k, (np.arctan2(fr.h, fr.rho) + 0.5 * np.pi) * k], axis=1)
    changed, new_lon, is_pole, seam = _seam_corners(fr, lon, fr.rho <= POLE_REL * radius, None)
    cv = base[fr.src[changed], 1]
    uv, out, vmap = weld_changed(
        base, fr.src, changed, (new_lon + np.pi) * k, cv, cfree=~is_pole, src_counts=fr.counts
    )
    extra = {
        **seam,
        "center": fr.center.tolist(),
        "axis": fr.axis.tolist(),
        "radius": radius,
        "tile_size": tile_size,
        "repeat": repeat,
        "tiles_per_unit": scale,
    }
    chart = np.zeros(mesh.n_faces, np.int64)
    shifted = changed[~is_pole]
    return _layout(fr, uv, out, vmap, is_pole.sum(), changed, shifted, "spherical", chart, extra)


def cylindrical(
    mesh: Mesh,
    *,
    center=None,
    axis="auto",
    caps: bool = False,
    tile_size: float = 1.0,
    repeat: float | None = None,
) -> UVLayout:
    """Cylinder map: u = r * phi around the axis, v = height along it, both in world units.

    r is the mean distance to the axis of the side-facing surface, so a real cylinder maps
    without stretch. ``caps=True`` maps faces within 30 degrees of the axis planarly as their
    own charts (1 = top, 2 = bottom).
    """
    _check_scale(tile_size, repeat)
    fr = _Frame(mesh, center, axis)
    along_s = _along(fr.sample_cross, fr.axis)
    # weight by the area seen from the side: cap faces do not pull the radius down
    radius = fr.surface_mean(fr.rho, 1.0 - along_s**2)
    scale = repeat / (TWO_PI * radius) if repeat else 1.0 / tile_size
    k = radius * scale

    lon = np.arctan2(fr.x, fr.y)
    h0 = fr.h[fr.used].min() if fr.used.any() else 0.0
    base = np.stack([(lon + np.pi) * k, (fr.h - h0) * scale], axis=1)
    chart = np.zeros(mesh.n_faces, np.int64)
    side = None
    if caps:
        along = _along(face_cross_t(fr.pos_t, fr.idx_t), fr.axis)
        cap_cos = np.cos(np.radians(CAP_ANGLE_DEG))
        chart[along >= cap_cos] = 1
        chart[along <= -cap_cos] = 2
        side = np.flatnonzero(chart == 0)
    pole = fr.rho <= POLE_REL * radius
    changed, new_lon, is_pole, seam = _seam_corners(fr, lon, pole, side)
    n_pole, shifted = is_pole.sum(), changed[~is_pole]
    cu, cv, cg = (new_lon + np.pi) * k, base[fr.src[changed], 1], np.zeros(len(changed), np.int64)
    if caps:
        capf = np.flatnonzero(chart)
        cc = fr.flat(capf)
        vs = fr.src[cc]
        # caps seen from outside: top (u = right, v = -front), bottom (u = right, v = front)
        sign = np.where(np.tile(chart[capf], 3) == 1, -1.0, 1.0)
        changed = np.concatenate([changed, cc])
        cu = np.concatenate([cu, fr.x[vs] * scale])
        cv = np.concatenate([cv, sign * fr.y[vs] * scale])
        cg = np.concatenate([cg, np.tile(chart[capf], 3)])
        is_pole = np.concatenate([is_pole, np.zeros(len(cc), bool)])
    uv, out, vmap = weld_changed(base, fr.src, changed, cu, cv, cg, ~is_pole, src_counts=fr.counts)
    extra = {
        **seam,
        "cap_faces": int((chart > 0).sum()),
        "center": fr.center.tolist(),
        "axis": fr.axis.tolist(),
        "radius": radius,
        "caps": caps,
        "tile_size": tile_size,
        "repeat": repeat,
        "tiles_per_unit": scale,
    }
    return _layout(fr, uv, out, vmap, n_pole, changed, shifted, "cylindrical", chart, extra)


def _along(cross: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Cosine between each face normal and the axis (0 for zero-area faces)."""
    twice_area = np.sqrt((cross * cross).sum(axis=0))
    return np.divide(axis @ cross, twice_area, out=np.zeros(len(twice_area)), where=twice_area > 0)


# chart k = (+X, -X, +Y, -Y, +Z, -Z): (u axis, u sign, v axis, v sign) with u x v = normal
_BOX = np.array(
    [[2, -1, 1, 1], [2, 1, 1, 1], [0, 1, 2, -1], [0, 1, 2, 1], [0, 1, 1, 1], [0, -1, 1, 1]]
)


def box(mesh: Mesh, *, tile_size: float = 1.0) -> UVLayout:
    """Six planar charts by dominant face-normal axis, in world units, none mirrored."""
    _check_scale(tile_size, None)
    pos_t, idx_t = _transposed(mesh)
    cross = face_cross_t(pos_t, idx_t)
    dom = np.argmax(np.abs(cross), axis=0)
    chart = 2 * dom + (cross[dom, np.arange(mesh.n_faces)] < 0)
    lo, hi = pos_t.min(axis=1), pos_t.max(axis=1)
    uvs = []
    for j in (0, 1):
        ax, sg = _BOX[chart, 2 * j], _BOX[chart, 2 * j + 1]
        coord = pos_t[ax[None, :], idx_t]
        # measured from the side the axis points away from, so every chart starts near 0
        uvs.append((np.where(sg > 0, coord - lo[ax], hi[ax] - coord) / tile_size).ravel())
    uv, out, vmap = weld_flat(uvs[0], uvs[1], idx_t.ravel(), np.tile(chart, 3))
    n_used = int((np.bincount(idx_t.ravel(), minlength=mesh.n_vertices) > 0).sum())
    stats = {
        "seam_vertices": int(len(uv) - n_used),
        "pole_vertices": 0,
        "n_split_vertices": int(len(uv) - n_used),
        "n_source_vertices": mesh.n_vertices,
        "charts_used": sorted(int(k) for k in np.unique(chart)),
        "tile_size": tile_size,
        "tiles_per_unit": 1.0 / tile_size,
    }
    return UVLayout(uv, out.reshape(3, -1).T, vmap, "box", chart, stats)
