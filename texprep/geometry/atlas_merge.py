"""Merge charts: glue neighbours rigidly in UV while the union stays within the stretch bounds.

Each round fits, for every pair of neighbouring charts, the rotation and translation that lay
the smaller chart's copies of their shared vertices onto the larger's (weighted by edge
length), picks a matching of pairs that close the largest share of a chart's boundary first,
glues each pair (shared vertices take the mean of their two copies) and keeps the union only if
it has no flipped face and its L2 and L-infinity stretch stay within the bounds. Only faces
around the shared vertices change, so a round costs the length of the boundaries, not the area.
Rejected pairs are never tried again (a superset of a chart that failed fails too).
"""

from __future__ import annotations

import numpy as np

from texprep.geometry.atlas_flatten import ChartSums, FaceStretch, chart_sums, face_stretch, l2_linf
from texprep.geometry.atlas_mesh import (
    FULL_TURN,
    ChartMesh,
    boundary_segments,
    corner_angle,
    sorted_unique,
)
from texprep.geometry.atlas_overlap import crossings


def normalise(cm: ChartMesh, label: np.ndarray, cuv: np.ndarray, fs: FaceStretch | None = None) -> np.ndarray:
    """Each chart scaled to its 3D area and mirrored (u -> -u) if it was laid out clockwise.
    ``fs``: every face's stretch terms at ``cuv`` when the caller has them."""
    faces = np.flatnonzero(label >= 0)
    k = int(label.max()) + 1 if len(faces) else 0
    fs = face_stretch(cm, faces, cuv[faces]) if fs is None else FaceStretch(*(a[faces] for a in fs))
    sums = chart_sums(cm, faces, label[faces], k, fs)
    scale = np.sqrt(sums.area / np.maximum(np.abs(sums.uv_area), 1e-300))
    scale[sums.area <= 0] = 1.0
    out = cuv.copy()
    lab = label[faces]
    out[faces] *= scale[lab][:, None, None]
    mirror = faces[sums.uv_area[lab] < 0]
    out[mirror, :, 0] *= -1.0
    return out


def merge_charts(
    cm: ChartMesh,
    label: np.ndarray,
    cuv: np.ndarray,
    *,
    max_l2: float,
    max_linf: float,
    min_fill: float = 0.0,
    max_rounds: int = 200,
) -> tuple[np.ndarray, np.ndarray]:
    """Merged chart ids (compact, -1 kept) and corner UVs; the inputs are not modified."""
    label = label.copy()
    cuv = normalise(cm, label, cuv)
    corners = cm.corners
    live = np.flatnonzero(label >= 0)
    k = int(label.max()) + 1 if len(live) else 0
    fs = face_stretch(cm, np.arange(cm.nf), cuv)
    sums = chart_sums(cm, live, label[live], k, FaceStretch(*(a[live] for a in fs)))
    fs = FaceStretch(*(a.copy() for a in fs))
    border = _border_faces(cm, label)  # only these can hold a union's boundary (merging only removes border)
    rejected = np.zeros(0, dtype=np.int64)  # pair keys lo * k + hi of failed unions
    moments = _moments(cm, label, cuv, k) if min_fill > 0 else None
    for _ in range(max_rounds):
        pairs = _pairs(cm, label, cuv, sums, k, min_fill, moments)
        if pairs is None:
            break
        key, keep, absorb, rot, zm, wm, prio, union_m = pairs
        allowed = ~np.isin(key, rejected) & np.isfinite(prio)
        sel = _matching(keep[allowed], absorb[allowed], prio[allowed], k)
        if not len(sel):
            break
        sel = np.flatnonzero(allowed)[sel]
        keep, absorb, rot, zm, wm = keep[sel], absorb[sel], rot[sel], zm[sel], wm[sel]
        label, cuv, fs, sums, newid, ok = _glue(cm, corners, label, cuv, fs, sums, k, keep,
                                                absorb, rot, zm, wm, max_l2, max_linf, border)
        rejected = _remap(np.r_[rejected, key[sel][~ok]], k, newid)
        if moments is not None:  # a union's moments are its parts' moved by the rigid fit
            alive = np.ones(k, dtype=bool)
            alive[absorb[ok]] = False
            moments = tuple(_updated(m, keep[ok], u[sel][ok])[alive] for m, u in zip(moments, union_m, strict=True))
        k = len(sums.area)
    return label, cuv


def _border_faces(cm: ChartMesh, label: np.ndarray) -> np.ndarray:
    """Faces with an edge on their chart's boundary (a cut, or a neighbour in another chart)."""
    other = np.append(label, -2)[cm.twin_face].reshape(-1, 3)  # no face across: -2
    return (other != label[:, None]).any(axis=1)


def _updated(values: np.ndarray, idx: np.ndarray, new: np.ndarray) -> np.ndarray:
    out = values.copy()
    out[idx] = new
    return out


def _pairs(cm, label, cuv, sums: ChartSums, k, min_fill: float = 0.0, moments=None):
    """Per neighbouring pair: key, kept/absorbed chart, rigid fit absorb -> keep, priority."""
    la, lb = label[cm.f1], label[cm.f2]
    cross = (la != lb) & (la >= 0) & (lb >= 0)
    if not cross.any():
        return None
    la, lb = la[cross], lb[cross]
    big_a = (sums.area[la] > sums.area[lb]) | ((sums.area[la] == sums.area[lb]) & (la < lb))
    keep = np.where(big_a, la, lb)
    absorb = np.where(big_a, lb, la)
    flat = cuv.reshape(-1, 2)
    ca, cb = cm.c1[cross], cm.c2[cross]
    wc = np.where(big_a[:, None], ca, cb).ravel()  # corners on the kept side
    zc = np.where(big_a[:, None], cb, ca).ravel()
    w = flat[wc, 0] + 1j * flat[wc, 1]
    z = flat[zc, 0] + 1j * flat[zc, 1]
    pk = np.minimum(la, lb).astype(np.int64) * k + np.maximum(la, lb)
    key, inv = np.unique(pk, return_inverse=True)
    first = np.zeros(len(key), dtype=np.int64)
    first[inv[::-1]] = np.arange(len(inv))[::-1]
    keep, absorb = keep[first], absorb[first]
    inv2 = np.repeat(inv, 2)
    om = np.repeat(cm.elen[cross], 2)
    total = np.bincount(inv2, om)
    cz = _csum(inv2, om * z) / total
    cw = _csum(inv2, om * w) / total
    zz, ww = z - cz[inv2], w - cw[inv2]
    c = _csum(inv2, om * np.conj(zz) * ww)
    rot = np.where(np.abs(c) > 0, c / np.maximum(np.abs(c), 1e-300), 1.0)
    shared = 0.5 * total
    perim = (
        np.bincount(la, cm.elen[cross], k) + np.bincount(lb, cm.elen[cross], k)
        + np.bincount(label[label >= 0], cm.boundary_len[label >= 0], k)
    )  # fmt: skip
    prio = -shared / np.maximum(np.minimum(perim[keep], perim[absorb]), 1e-300)
    # fill: area / the rectangle of the same second moments (1 for a rectangle); an L or a C
    # packs badly, so a union must fill at least min_fill or fill no less than its parts
    union_m = None
    if min_fill > 0:
        t = cw - rot * cz  # z' = rot z + t maps the absorbed chart onto the kept one
        m0, m1, m2, mq = moments
        a0, a1, a2, aq = m0[absorb], m1[absorb], m2[absorb], mq[absorb]
        u0 = m0[keep] + a0
        u1 = m1[keep] + rot * a1 + t * a0
        u2 = m2[keep] + rot * rot * a2 + 2 * rot * t * a1 + t * t * a0
        uq = mq[keep] + aq + 2 * np.real(np.conj(t) * rot * a1) + np.abs(t) ** 2 * a0
        f_union = _fill(u0, u1, u2, uq)
        f_parts = np.minimum(_fill(m0[keep], m1[keep], m2[keep], mq[keep]), _fill(a0, a1, a2, aq))
        prio = np.where((f_union >= min_fill) | (f_union >= f_parts), prio, np.inf)
        union_m = (u0, u1, u2, uq)
    return key, keep, absorb, rot, cz, cw, prio, union_m


def _moments(cm, label, cuv, k):
    """Per chart: area, and the area integrals of z, z^2 and |z|^2 with z = u + i v."""
    live = np.flatnonzero(label >= 0)
    lab = label[live]
    z = cuv[live, :, 0] + 1j * cuv[live, :, 1]
    z1, z2, z3 = z[:, 0], z[:, 1], z[:, 2]
    a = cm.area[live]
    m0 = np.bincount(lab, a, k)
    m1 = _csum(lab, a * (z1 + z2 + z3) / 3, k)
    m2 = _csum(lab, a * (z1 * z1 + z2 * z2 + z3 * z3 + z1 * z2 + z2 * z3 + z3 * z1) / 6, k)
    sq = np.abs(z1) ** 2 + np.abs(z2) ** 2 + np.abs(z3) ** 2
    cross = np.real(z1 * np.conj(z2) + z2 * np.conj(z3) + z3 * np.conj(z1))
    mq = np.bincount(lab, a * (sq + cross) / 6, k)
    return m0, m1, m2, mq


def _fill(m0, m1, m2, mq):
    """Area over 12 sqrt(l1 l2), l1 >= l2 the principal second moments per unit area."""
    m0 = np.maximum(m0, 1e-300)
    mu = m1 / m0
    s = m2 / m0 - mu * mu
    t = mq / m0 - np.abs(mu) ** 2
    l1 = np.maximum(0.5 * (t + np.abs(s)), 1e-300)
    l2 = np.maximum(0.5 * (t - np.abs(s)), 1e-300)
    return m0 / (12 * np.sqrt(l1 * l2))


def _csum(idx: np.ndarray, values: np.ndarray, n: int = 0) -> np.ndarray:
    return np.bincount(idx, values.real, n) + 1j * np.bincount(idx, values.imag, n)


def _matching(keep: np.ndarray, absorb: np.ndarray, prio: np.ndarray, k: int) -> np.ndarray:
    """Greedy matching by priority: each chart in at most one pair this round."""
    used = np.zeros(k, dtype=bool)
    chosen = []
    for i in np.argsort(prio, kind="stable").tolist():
        a, b = keep[i], absorb[i]
        if used[a] or used[b]:
            continue
        used[a] = used[b] = True
        chosen.append(i)
    return np.array(chosen, dtype=np.int64)


def _glue(cm, corners, label, cuv, fs, sums, k, keep, absorb, rot, zm, wm, max_l2, max_linf, border):
    """Try every selected pair at once; commit the unions that pass. Returns the new state
    (``fs`` and ``border``, the faces on a chart's border, are updated in place)."""
    target = np.arange(k)
    target[absorb] = keep
    cand = np.where(label >= 0, target[np.maximum(label, 0)], -1)
    r, a_zm, a_wm = np.ones(k, complex), np.zeros(k, complex), np.zeros(k, complex)
    r[absorb], a_zm[absorb], a_wm[absorb] = rot, zm, wm
    is_abs = np.zeros(k + 1, dtype=bool)
    is_abs[absorb] = True
    moved = np.flatnonzero(is_abs[label])  # label -1 indexes the False sentinel
    new = cuv.copy()
    lm = label[moved]
    z = cuv[moved, :, 0] + 1j * cuv[moved, :, 1]
    z = r[lm][:, None] * (z - a_zm[lm][:, None]) + a_wm[lm][:, None]
    new[moved, :, 0], new[moved, :, 1] = z.real, z.imag
    # shared vertices: ends of the edges between each kept chart and its absorbed one
    la, lb = label[cm.f1], label[cm.f2]
    joined = (la != lb) & (la >= 0) & (lb >= 0)
    joined &= cand[cm.f1] == cand[cm.f2]
    verts = np.r_[cm.tri.reshape(-1)[cm.c1a[joined]], cm.tri.reshape(-1)[cm.c1b[joined]]]
    owner = np.r_[cand[cm.f1[joined]], cand[cm.f1[joined]]]
    sv = sorted_unique(owner.astype(np.int64) * len(cm.P) + verts)
    # one shared chain keeps a disk a disk (V - E = 1); two would close a ring, which overlaps
    chains = np.bincount(sv // len(cm.P), minlength=k) - np.bincount(cand[cm.f1[joined]], minlength=k)
    row, corner = corners.expand(sv % len(cm.P))
    mine = cand[corner // 3] == sv[row] // len(cm.P)
    row, corner = row[mine], corner[mine]
    flat = new.reshape(-1, 2)
    cnt = np.bincount(row, minlength=len(sv))
    mean = np.stack([np.bincount(row, flat[corner, 0], len(sv)), np.bincount(row, flat[corner, 1], len(sv))], 1)
    flat[corner] = mean[row] / cnt[row][:, None]
    changed = np.flatnonzero(_mask(corner // 3, cm.nf))  # sorted, each face once
    fs_new = face_stretch(cm, changed, new[changed])
    lc = cand[changed]
    good = cm.good[changed]

    def delta(old: np.ndarray, now: np.ndarray) -> np.ndarray:
        return np.bincount(lc, now, k) - np.bincount(lc, old, k)

    union = ChartSums(
        area=sums.area + _to(sums.area, absorb, keep),
        uv_area=sums.uv_area + _to(sums.uv_area, absorb, keep) + delta(fs.uv_area[changed], fs_new.uv_area),
        energy=sums.energy + _to(sums.energy, absorb, keep) + delta(fs.energy[changed], fs_new.energy),
        inv_smin=np.maximum(sums.inv_smin, _max_to(sums.inv_smin, absorb, keep, k)),
        flips=sums.flips + _to(sums.flips, absorb, keep)
        + delta(good & (fs.uv_area[changed] <= 0), good & (fs_new.uv_area <= 0)),
    )  # fmt: skip
    np.maximum.at(union.inv_smin, lc, fs_new.inv_smin)
    flips = union.flips
    l2, linf = l2_linf(union)
    ok = (flips[keep] == 0) & (l2[keep] <= max_l2) & (linf[keep] <= max_linf)
    # the glued pieces must not overlap: no boundary of one may cross the other's
    in_union = np.flatnonzero(border & (cand >= 0) & _mask(keep[ok], k + 1)[np.where(cand >= 0, cand, k)])
    h, a, b, va, vb = boundary_segments(cm, cand, in_union, new)
    group, side = cand[h // 3], is_abs[label[h // 3]].astype(np.int64)
    near = _near_other_side(group, side, a, b, k)
    cross = crossings(group[near], side[near], a[near], b[near], va[near], vb[near], k)
    ok &= cross[keep] == 0
    # nor fold over each other around a glued vertex (wedges sharing it: more than a full turn)
    angle = corner_angle(new, corner)
    turn = np.bincount(row, angle, len(sv))
    over = np.zeros(k, dtype=bool)
    over[(sv // len(cm.P))[turn > FULL_TURN]] = True
    ok &= ~over[keep] & (chains[keep] == 1)
    # commit the accepted unions
    accept = np.zeros(k, dtype=bool)
    accept[keep[ok]] = True
    border[in_union[accept[cand[in_union]]]] = False  # a committed union's border: its segments' faces
    border[(h // 3)[accept[group]]] = True
    commit = np.flatnonzero((cand >= 0) & accept[np.maximum(cand, 0)] & (is_abs[label] | _mask(changed, cm.nf)))
    cuv[commit] = new[commit]
    take = accept[lc]
    for arr, val in zip(fs, fs_new, strict=True):
        arr[changed[take]] = val[take]
    merged_into = np.arange(k)
    merged_into[absorb[ok]] = keep[ok]
    label = np.where(label >= 0, merged_into[np.maximum(label, 0)], -1)
    fields = {}
    for name in ChartSums._fields:
        cur = getattr(sums, name).copy()
        cur[keep[ok]] = getattr(union, name)[keep[ok]]
        fields[name] = cur
    alive = np.ones(k, dtype=bool)
    alive[absorb[ok]] = False
    compact = np.cumsum(alive) - 1
    label = np.where(label >= 0, compact[np.maximum(label, 0)], -1)
    sums = ChartSums(*(fields[n][alive] for n in ChartSums._fields))
    return label, cuv, fs, sums, compact[merged_into], ok


def _near_other_side(group, side, a, b, k) -> np.ndarray:
    """Segments whose box meets the box of the other part's boundary (only those can cross)."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    part = 2 * group + side  # flat (chart, side) index: ufunc.at is fast on one dimension
    box_lo = np.full((2 * k, 2), np.inf)
    box_hi = np.full((2 * k, 2), -np.inf)
    for d in range(2):
        np.minimum.at(box_lo[:, d], part, lo[:, d])
        np.maximum.at(box_hi[:, d], part, hi[:, d])
    other = part ^ 1
    olo, ohi = box_lo[other], box_hi[other]
    return np.all((lo <= ohi) & (hi >= olo), axis=1)


def _to(values: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """values[src] added at dst (length of values)."""
    out = np.zeros_like(values)
    np.add.at(out, dst, values[src])
    return out


def _max_to(values: np.ndarray, src: np.ndarray, dst: np.ndarray, k: int) -> np.ndarray:
    out = np.zeros(k)
    np.maximum.at(out, dst, values[src])
    return out


def _mask(idx: np.ndarray, n: int) -> np.ndarray:
    m = np.zeros(n, dtype=bool)
    m[idx] = True
    return m


def _remap(rejected: np.ndarray, k_old: int, newid: np.ndarray) -> np.ndarray:
    """Pair keys of rejected unions in the new chart ids (a merged chart inherits its parts')."""
    a, b = newid[rejected // k_old], newid[rejected % k_old]
    k_new = int(newid.max()) + 1 if len(newid) else 0
    keep = a != b
    return sorted_unique(np.minimum(a, b)[keep].astype(np.int64) * k_new + np.maximum(a, b)[keep])
