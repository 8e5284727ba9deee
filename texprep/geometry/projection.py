"""Analytic UV projections (spherical, cylindrical, box) in tiles of a tiling texture.

Formulas, seam and pole rules, the scale rule and the auto axis: docs/projections.md.
"""

from __future__ import annotations

import numpy as np

from texprep.geometry.seams import weld_changed, weld_flat, weld_groups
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


def _corners(pos_t: np.ndarray, idx_t: np.ndarray, positions: np.ndarray | None = None):
    """The (3, F) positions of corners 0, 1 and 2 of every face, gathered once for every fit.

    Each is the transpose of an (F, 3) C-ordered gather: BLAS sums the fits' matmuls in an
    order that depends on the memory layout, and this is the one the axes were always fitted on
    (np.take's (3, F) rows change their last bits). ``positions`` (the (N, 3) rows of pos_t,
    when the caller has them) gives the same arrays faster: one row gather per corner.
    """
    if positions is not None:
        return tuple(np.take(positions, i, axis=0).T for i in idx_t)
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
    c = _mv(f, twice) / total
    d = f - c[:, None]
    m = _cross_rows(n, d)
    moment = _gram(m * twice, m)
    spread = float(((d * d).sum(axis=0) * twice).sum())
    ev, vec = np.linalg.eigh(moment)
    if not (ev[1] > REVOLUTION_MIN * spread and ev[0] <= REVOLUTION_RATIO * ev[1]):
        return None
    return vec[:, 0], c


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.cross(a, b, axis=0) of (3, F) arrays: its products into its (F, 3) buffer, returned as
    the same (3, F) view, without its two input copies (the moment's matmul reads this layout)."""
    cp = np.empty((a.shape[1], 3))
    tmp = np.empty(a.shape[1])
    for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):  # cp_k = a_i b_j - a_j b_i
        np.multiply(a[i], b[j], out=cp[:, k])
        np.multiply(a[j], b[i], out=tmp)
        cp[:, k] -= tmp
    return cp.T


# Sums over faces by numpy, not BLAS: OpenBLAS splits a long dot product over its threads, so
# its last bits (and every UV after) depended on the machine's core count (tested).
def _mv(a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """a (3, N) @ w (N,) as three numpy (pairwise) sums."""
    return np.array([(a[i] * w).sum() for i in range(3)])


def _gram(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (3, N) @ b.T (N, 3) as nine numpy sums."""
    return np.array([[(a[i] * b[j]).sum() for j in range(3)] for i in range(3)])


def _dot3(v: np.ndarray, d: np.ndarray) -> np.ndarray:
    """v (3,) @ d (3, N), elementwise (no BLAS)."""
    return v[0] * d[0] + v[1] * d[1] + v[2] * d[2]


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
    mean = _mv(s, area) / (3.0 * total)
    # E[x x^T] over a triangle = (sum_i v_i v_i^T + s s^T) / 12 with s = v0 + v1 + v2
    second = sum(_gram(p * area, p) for p in (a, b, c, s))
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
    """Mesh in the projection frame: per-vertex height h along the axis and (x, y) across.

    Corner k of face f is flat corner 3 f + k: ``src`` is the mesh's own index buffer, so no
    (3, F) copy of it is made and the output indices come out in (F, 3) order.
    """

    def __init__(self, mesh: Mesh, center, axis) -> None:
        self.pos_t = np.ascontiguousarray(mesh.positions.T)
        self.idx = mesh.indices
        self.n_faces = mesh.n_faces
        self.src = self.idx.reshape(-1)
        self.counts = np.bincount(self.src, minlength=mesh.n_vertices)
        self.used = self.counts > 0
        step = max(1, -(-mesh.n_faces // SAMPLE_FACES))
        self.sample = np.ascontiguousarray(self.idx[::step].T)  # contiguous: faster gathers
        corners = _corners(self.pos_t, self.sample, mesh.positions)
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
        self.h, self.x, self.y = _dot3(self.axis, d), _dot3(right, d), _dot3(front, d)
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
            return float((per_face * w).sum() / total)
        value = float(per_vertex[self.used].mean()) if self.used.any() else 0.0
        return value if value > 0 else 1.0

    def flat(self, faces: np.ndarray) -> np.ndarray:
        """Flat corner ids 3 f + k of all corners of ``faces``, all corners 0 first, then 1, 2."""
        return (3 * faces + np.arange(3)[:, None]).ravel()


def _wrap(x: np.ndarray) -> np.ndarray:
    return x - TWO_PI * np.round(x / TWO_PI)


# _seam_faces: longitude octants; a pole vertex's code is above every octant
OCTANT = np.pi / 4
POLE_CODE = 255


def _seam_faces(idx: np.ndarray, lon: np.ndarray, pole: np.ndarray) -> np.ndarray:
    """Faces (rows of ``idx``) spanning more than pi - 1e-9 in longitude or touching a pole.

    A one-byte octant per vertex screens the faces first: corners at most two octants apart
    span less than 3 pi / 4, so only the few faces with octants 3 or more apart (or a pole
    code) get the exact float test, which is the same test on the same values.
    """
    with np.errstate(invalid="ignore"):  # a NaN's code is any: its faces fail the exact test
        code = ((lon + np.pi) * (1.0 / OCTANT)).astype(np.uint8)  # 0..8
    code[pole] = POLE_CODE
    c = np.take(code, idx, mode="wrap")  # indices are valid: skip take's bounds checks
    hi = np.maximum(np.maximum(c[:, 0], c[:, 1]), c[:, 2])
    lo = np.minimum(np.minimum(c[:, 0], c[:, 1]), c[:, 2])
    cand = np.flatnonzero((hi - lo >= 3) | (hi == POLE_CODE))
    i = idx[cand].T
    lc = np.take(lon, i)
    span = np.maximum(np.maximum(lc[0], lc[1]), lc[2]) - np.minimum(np.minimum(lc[0], lc[1]), lc[2])
    pc = np.take(pole, i)
    return cand[(span > np.pi - 1e-9) | pc[0] | pc[1] | pc[2]]


def _seam_corners(fr: _Frame, lon: np.ndarray, pole: np.ndarray, faces: np.ndarray | None):
    """The corners whose longitude the seam and pole rules change (see docs/projections.md).

    Returns flat corner ids, their new longitudes, whether each is a pole corner, and stats.
    Only faces spanning more than pi in longitude or touching a pole are looked at.
    """
    idx = fr.idx if faces is None else fr.idx[faces]
    work = _seam_faces(idx, lon, pole)
    face = work if faces is None else faces[work]
    iw = idx[work].T
    lw = np.take(lon, iw)
    pw = np.take(pole, iw)
    # a face the axis passes through winds once around it: its nearest corner acts as a pole
    turn = _wrap(lw[1] - lw[0]) + _wrap(lw[2] - lw[1]) + _wrap(lw[0] - lw[2])
    pierced = np.flatnonzero(~pw.any(axis=0) & (np.abs(turn) > np.pi))
    pw[np.argmin(fr.rho[iw[:, pierced]], axis=0), pierced] = True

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
    # all corners 0 first, then 1 and 2: the order pole vertices are numbered in
    flat = (3 * face + np.arange(3)[:, None])[changed]
    stats = {"seam_faces": int(seam.sum()), "pierced_faces": int(len(pierced))}
    return flat, lw[changed], pw[changed], stats


def _columns(u: np.ndarray, v: np.ndarray, ku: float, kv: float | None = None) -> np.ndarray:
    """np.stack([u * ku, v * kv], axis=1) (kv defaults to ku), written straight into its columns."""
    out = np.empty((len(u), 2))
    np.multiply(u, ku, out=out[:, 0])
    np.multiply(v, ku if kv is None else kv, out=out[:, 1])
    return out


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
    for fresh in (uv, out, vmap, chart):  # ours alone: read-only, UVLayout keeps them without a copy
        fresh.setflags(write=False)
    return UVLayout(uv, out.reshape(-1, 3), vmap, method, chart, stats)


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
    base = _columns((lon + np.pi), np.arctan2(fr.h, fr.rho) + 0.5 * np.pi, k)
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
    h0 = (fr.h if fr.used.all() else fr.h[fr.used]).min() if fr.used.any() else 0.0
    base = _columns(lon + np.pi, fr.h - h0, k, scale)
    chart = np.zeros(mesh.n_faces, np.int64)
    side = None
    if caps:
        along = _along(face_cross_t(fr.pos_t, np.ascontiguousarray(fr.idx.T)), fr.axis)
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
    return np.divide(_dot3(axis, cross), twice_area, out=np.zeros(len(twice_area)), where=twice_area > 0)


# chart k = (+X, -X, +Y, -Y, +Z, -Z): (u axis, u sign, v axis, v sign) with u x v = normal
_BOX = np.array(
    [[2, -1, 1, 1], [2, 1, 1, 1], [0, 1, 2, -1], [0, 1, 2, 1], [0, 1, 1, 1], [0, -1, 1, 1]]
)


def box(mesh: Mesh, *, tile_size: float = 1.0) -> UVLayout:
    """Six planar charts by dominant face-normal axis, in world units, none mirrored."""
    _check_scale(tile_size, None)
    pos_t = np.ascontiguousarray(mesh.positions.T)
    chart = box_charts(mesh.positions, mesh.indices)
    lo, hi = pos_t.min(axis=1), pos_t.max(axis=1)
    if np.isfinite((hi - lo) / tile_size).all():  # then every UV is finite: welds by (vertex, chart)
        primary, pg, extra, eg, out = weld_groups(mesh.indices, chart.astype(np.int8), mesh.n_vertices)
        n = len(primary)
        uv = np.empty((n + len(extra), 2))
        for j in (0, 1):
            uv[:n, j] = _box_uv(pos_t, lo, hi, primary, pg, j, tile_size)
            uv[n:, j] = _box_uv(pos_t, lo, hi, extra, eg, j, tile_size)
        vmap = np.concatenate([primary, extra])
        n_used = n
    else:  # NaN or infinite coordinates: corners compared one by one, as weld_flat does
        idx_t = np.ascontiguousarray(mesh.indices.T)
        uvs = [_box_uv(pos_t, lo, hi, idx_t, chart, j, tile_size).ravel() for j in (0, 1)]
        uv, out, vmap = weld_flat(uvs[0], uvs[1], idx_t.ravel(), np.tile(chart, 3))
        out = np.ascontiguousarray(out.reshape(3, -1).T)
        n_used = int((np.bincount(idx_t.ravel(), minlength=mesh.n_vertices) > 0).sum())
    stats = {
        "seam_vertices": int(len(uv) - n_used),
        "pole_vertices": 0,
        "n_split_vertices": int(len(uv) - n_used),
        "n_source_vertices": mesh.n_vertices,
        "charts_used": np.flatnonzero(np.bincount(chart, minlength=6)).tolist(),
        "tile_size": tile_size,
        "tiles_per_unit": 1.0 / tile_size,
    }
    for fresh in (uv, out, vmap, chart):  # ours alone: read-only, UVLayout keeps them without a copy
        fresh.setflags(write=False)
    return UVLayout(uv, out, vmap, "box", chart, stats)


def _box_uv(pos_t, lo, hi, vertex, chart, j: int, tile_size: float) -> np.ndarray:
    """Coordinate j (0 = u, 1 = v) of ``vertex`` in box chart ``chart`` (arrays of one shape)."""
    ax, sg = _BOX[chart, 2 * j], _BOX[chart, 2 * j + 1]
    coord = pos_t[ax, vertex]
    # measured from the side the axis points away from, so every chart starts near 0
    return np.where(sg > 0, coord - lo[ax], hi[ax] - coord) / tile_size


# box_charts works through this many faces at a time (its temporaries stay in cache)
CHART_BLOCK = 1 << 14


def box_charts(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Per face the box chart 2 * axis + (normal along it < 0) of its dominant normal axis.

    The normal is corner_cross's (b - a) x (c - a), the same operations on the same values in
    cache-sized blocks; argmax keeps the first axis on a tie.
    """
    chart = np.empty(len(indices), np.int64)
    for lo in range(0, len(indices), CHART_BLOCK):
        tri = positions[indices[lo : lo + CHART_BLOCK]]  # (B, corner, xyz)
        cross = corner_cross(tri[:, 0].T, tri[:, 1].T, tri[:, 2].T)
        dom = np.argmax(np.abs(cross), axis=0)
        neg = np.take_along_axis(cross, dom[None], axis=0)[0] < 0
        chart[lo : lo + CHART_BLOCK] = 2 * dom + neg
    return chart
