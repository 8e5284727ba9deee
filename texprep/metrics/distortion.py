"""Texture distortion metrics of a UV map: per-face arrays and a JSON-ready summary.

Formulas, normalisation and percentile definitions are in docs/metrics.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from texprep.errors import InputError
from texprep.metrics.charts import flipped_faces, uv_topology, weld_positions
from texprep.metrics.jacobian import Jacobians, face_frames, jacobians, sigma1, singular_values
from texprep.types import Mesh, UVLayout

DEGENERATE_REL = 1e-12  # a face below this fraction of the mean face area counts as zero-area


@dataclass(frozen=True, eq=False)
class FaceDistortion:
    """Per-face distortion arrays (read-only), for heat maps and for `measure`.

    Degenerate faces (zero 3D or UV area) carry neutral values (K = 1, stretch = 1,
    log_area = 0) so no array holds NaN or inf; use ``degenerate`` to mask them.
    """

    area3d: np.ndarray
    area_uv: np.ndarray  # signed, in texel-aspect-corrected UV units
    sigma1: np.ndarray
    sigma2: np.ndarray
    sigma1_hat: np.ndarray
    sigma2_hat: np.ndarray
    K: np.ndarray
    log_area: np.ndarray
    stretch: np.ndarray
    flipped: np.ndarray
    degenerate: np.ndarray
    chart_id: np.ndarray


@dataclass(frozen=True, eq=False)
class _Analysis:
    faces: FaceDistortion
    scale_k: float
    n_charts: int
    seam_lengths: np.ndarray
    area_uv_raw: np.ndarray  # signed UV area without the texel-aspect factor
    uv_in_unit_square: bool


def _readonly(**arrays: np.ndarray) -> dict[str, np.ndarray]:
    for a in arrays.values():
        if a is not None:
            a.setflags(write=False)
    return arrays


def _check(positions: Any, indices: Any, uv: Any, texel_aspect: float):
    """Validate and convert inputs; every failure is a one-line InputError."""
    try:
        pos = np.ascontiguousarray(positions, dtype=np.float64)
        idx = np.ascontiguousarray(indices, dtype=np.int64)
        tex = np.ascontiguousarray(uv, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"metrics: cannot read mesh arrays ({exc})") from exc
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise InputError(f"metrics: positions must be (N, 3), got {pos.shape}")
    if idx.ndim != 2 or idx.shape[1] != 3 or len(idx) == 0:
        raise InputError(f"metrics: indices must be a non-empty (F, 3) array, got {idx.shape}")
    if tex.shape != (len(pos), 2):
        raise InputError(f"metrics: uv must be ({len(pos)}, 2), got {tex.shape}")
    if idx.min() < 0 or idx.max() >= len(pos):
        raise InputError(f"metrics: indices must lie in [0, {len(pos)})")
    if not np.isfinite(pos).all():
        raise InputError("metrics: positions contain NaN or infinity")
    if not np.isfinite(tex).all():
        raise InputError("metrics: uv contains NaN or infinity")
    if not (math.isfinite(texel_aspect) and texel_aspect > 0):
        raise InputError(f"metrics: texel_aspect must be a positive number, got {texel_aspect}")
    return pos, idx, tex


def _analyse(positions, indices, uv, texel_aspect: float, pos_id=None, per_face=True) -> _Analysis:
    """Per-face arrays and what the summary needs; ``per_face=False`` (for `measure`) skips
    the arrays the summary never reads (sigma-hat and stretch, left as None)."""
    pos, idx, tex = _check(positions, indices, uv, texel_aspect)
    if pos_id is None:
        pos_id = weld_positions(pos)
    # first, while no per-face array is held: its sort and graph are the measure's memory peak
    topo = uv_topology(idx, np.asarray(pos_id, dtype=np.int64), tex)
    sv = _singulars(pos, idx, tex, texel_aspect, per_face)
    s1, s2, degenerate, area_uv = sv.sigma1, sv.sigma2, sv.degenerate, sv.area_uv
    flipped = flipped_faces(area_uv, topo.chart_id, ~degenerate)
    seam = pos[topo.seam_a] - pos[topo.seam_b]
    faces = FaceDistortion(
        **_readonly(
            area3d=sv.area3d,
            area_uv=area_uv,
            sigma1=s1,
            sigma2=s2,
            sigma1_hat=sv.sigma1_hat,
            sigma2_hat=sv.sigma2_hat,
            K=sv.K,
            log_area=sv.log_area,
            stretch=sv.stretch,
            flipped=flipped,
            degenerate=degenerate,
            chart_id=topo.chart_id,
        )
    )
    return _Analysis(
        faces=faces,
        scale_k=sv.k,
        n_charts=topo.n_charts,
        seam_lengths=np.sqrt(np.einsum("ij,ij->i", seam, seam)),
        area_uv_raw=sv.area_raw,
        uv_in_unit_square=sv.in_unit,
    )


@dataclass(frozen=True)
class _Singulars:
    """Per-face singular values and areas (no topology): what L2 and the summary read."""

    area3d: np.ndarray
    area_uv: np.ndarray
    area_raw: np.ndarray
    sigma1: np.ndarray
    sigma2: np.ndarray
    sigma1_hat: np.ndarray | None
    sigma2_hat: np.ndarray | None
    stretch: np.ndarray | None
    K: np.ndarray
    log_area: np.ndarray
    degenerate: np.ndarray
    bad: np.ndarray
    k: float
    in_unit: bool


def _narrow(rows: np.ndarray) -> list[np.ndarray]:
    """Each row of float64 ``rows`` as float32 where that holds its values exactly (positions
    and u as a .glb stores them): half the gather traffic, and the float64 differences taken
    of the widened values are the same numbers."""
    out = []
    with np.errstate(over="ignore"):  # a value beyond float32 becomes inf: not exact, kept
        for row in rows:
            narrow = row.astype(np.float32)
            out.append(narrow if np.array_equal(narrow, row) else np.ascontiguousarray(row))
    return out


BLOCK = 1 << 14  # faces per block of the Jacobian pass: its temporaries stay in cache


def _corner_differences(rows: list[np.ndarray], corner: np.ndarray, d1: np.ndarray, d2: np.ndarray,
                        buffers: dict, value_range: bool = False) -> tuple[float, float]:
    """d1[c] = row_c[corner 1] - row_c[corner 0] and d2[c] = row_c[corner 2] - row_c[corner 0]
    in float64; with ``value_range`` also (min, max) of the gathered values.

    One gather buffer per dtype serves every row (fewer fresh pages); the indices are checked,
    so mode "clip" gathers the same values without the buffering "raise" does with ``out``.
    """
    lo, hi = math.inf, -math.inf
    for c, row in enumerate(rows):
        buf = buffers.get(row.dtype)
        if buf is None or buf.shape != corner.shape:
            buf = buffers[row.dtype] = np.empty(corner.shape, dtype=row.dtype)
        np.take(row, corner, out=buf, mode="clip")  # buf[i] = the row's value at corner i
        np.subtract(buf[1], buf[0], out=d1[c], dtype=np.float64)
        np.subtract(buf[2], buf[0], out=d2[c], dtype=np.float64)
        if value_range:
            lo, hi = min(lo, float(buf.min())), max(hi, float(buf.max()))
    return lo, hi


class _Block:
    """The Jacobian pass over any set of faces: buffers sized for one block, reused."""

    def __init__(self, pos: np.ndarray, tex: np.ndarray, texel_aspect: float, value_range: bool):
        self.pos_rows, self.tex_rows = _narrow(pos.T), _narrow(tex.T)
        self.aspect, self.value_range = texel_aspect, value_range
        self.lo, self.hi = math.inf, -math.inf
        self.buffers: dict = {}

    def __call__(self, corner: np.ndarray) -> tuple[np.ndarray, np.ndarray, Jacobians]:
        """(3D area, raw signed UV area, Jacobian) of the faces whose corners are ``corner`` (3, B);
        every step is elementwise, so a face gets the same bits in any block."""
        n = corner.shape[1]
        e, f = np.empty((3, n)), np.empty((3, n))  # edge vectors p1 - p0 and p2 - p0
        _corner_differences(self.pos_rows, corner, e, f, self.buffers)
        frames = face_frames(e, f)
        d1, d2 = np.empty((2, n)), np.empty((2, n))
        lo, hi = _corner_differences(self.tex_rows, corner, d1, d2, self.buffers, self.value_range)
        self.lo, self.hi = min(self.lo, lo), max(self.hi, hi)
        area_raw = np.multiply(d1[0], d2[1])
        area_raw -= np.multiply(d1[1], d2[0])
        area_raw *= 0.5  # in place, the operations of (d1u d2v - d1v d2u) / 2
        if self.aspect != 1.0:
            d1[0] *= self.aspect  # texel-aspect-corrected u
            d2[0] *= self.aspect
        return frames.area, area_raw, jacobians(frames, d1, d2)


def _singulars(pos: np.ndarray, idx: np.ndarray, tex: np.ndarray, texel_aspect: float, per_face: bool) -> _Singulars:
    """The face Jacobians' singular values of checked arrays (see _analyse)."""
    n = len(idx)
    corner = np.ascontiguousarray(idx.T)  # (3, F): every gathered row is contiguous
    # every used UV lies in the unit square when every UV does (the usual case); else look
    in_unit = bool(tex.min() >= 0.0 and tex.max() <= 1.0)
    block = _Block(pos, tex, texel_aspect, value_range=not in_unit)
    area3d, area_raw, s1 = np.empty(n), np.empty(n), np.empty(n)
    for lo in range(0, n, BLOCK):  # in blocks: the temporaries stay in cache, and few fresh pages
        part = slice(lo, lo + BLOCK)
        area3d[part], area_raw[part], jac = block(corner[:, part])
        s1[part] = sigma1(jac)
    in_unit = in_unit or (block.lo >= 0.0 and block.hi <= 1.0)
    total3d = float(area3d.sum())
    if not total3d > 0:
        raise InputError("metrics: the model has zero total surface area")
    area_uv = area_raw * texel_aspect
    abs_uv = np.abs(area_uv)
    total_uv = float(abs_uv.sum())
    if not total_uv > 0:
        raise InputError("metrics: the UVs have zero total area")
    zero3d = area3d <= DEGENERATE_REL * total3d / n
    degenerate = zero3d | (abs_uv <= DEGENERATE_REL * total_uv / n)
    bad = np.nonzero(degenerate)[0]
    if len(bad) == n:
        raise InputError("metrics: every face has zero 3D or UV area")
    # sigma2 = |alpha| / (A sigma1) below; the SVD's own sigma2 is only needed where that fails
    s2_bad = singular_values(block(np.ascontiguousarray(corner[:, bad]))[2])[1] if len(bad) else s1[:0]
    del corner
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if len(bad):
            k2 = float(np.delete(abs_uv, bad).sum() / np.delete(area3d, bad).sum())
        else:
            k2 = total_uv / total3d
        ratio = abs_uv / area3d  # = sigma1 * sigma2, exact for the invariants
        s2v = ratio / s1
        np.minimum(s2v, s1, out=s2v)
        s2v[bad] = s2_bad
        s2 = s2v
        s1[zero3d] = 0.0
        s2[zero3d] = 0.0
        k = math.sqrt(k2)
        big_k = s1 / s2
        log_area = np.log(ratio / k2)
        s1h = s2h = stretch = None
        if per_face:
            s1h, s2h = s1 / k, s2 / k
            stretch = np.sqrt(0.5 * (s1h**-2 + s2h**-2))
            stretch[bad] = 1.0
    big_k[bad] = 1.0  # neutral values: degenerate faces never show NaN or inf
    log_area[bad] = 0.0
    return _Singulars(area3d, area_uv, area_raw, s1, s2, s1h, s2h, stretch, big_k, log_area, degenerate, bad, k,
                      in_unit)


def face_distortion(
    positions: Any,
    indices: Any,
    uv: Any,
    texel_aspect: float = 1.0,
    *,
    position_ids: Any = None,
) -> FaceDistortion:
    """Per-face distortion of the map positions -> uv (see FaceDistortion).

    ``position_ids`` (one int per vertex) says which vertices are the same surface point, e.g.
    a UVLayout's vmapping; by default vertices with equal positions are welded.
    """
    return _analyse(positions, indices, uv, texel_aspect, position_ids).faces


def weighted_percentile(values: np.ndarray, weights: np.ndarray, q: Any) -> np.ndarray:
    """Area-weighted percentile (q in [0, 100]); equal weights give numpy's 'hazen' method.

    Sorted value i sits at cumulative weight c_i - w_i / 2 (normalised to [0, 1]); values in
    between are interpolated linearly and the ends are clamped.
    """
    order = np.argsort(values)
    w = weights[order]
    mid = np.cumsum(w)
    total = mid[-1]
    mid -= np.multiply(w, 0.5, out=w)  # in place, the operations of (c - w / 2) / c[-1]
    mid /= total
    x = np.asarray(q, dtype=np.float64) / 100.0
    # interp reads only the two values around each x: gather those, not every sorted value
    j = np.clip(np.searchsorted(mid, np.atleast_1d(x), side="right") - 1, 0, len(mid) - 1)
    near = np.unique(np.concatenate([j, np.minimum(j + 1, len(mid) - 1)]))
    return np.interp(x, mid[near], values[order[near]])


def _valid(values: np.ndarray, bad: np.ndarray) -> np.ndarray:
    return np.delete(values, bad) if len(bad) else values


def _weights(area3d: np.ndarray, sigma1: np.ndarray, sigma2: np.ndarray, bad: np.ndarray):
    """Area weights (degenerate faces 0, summing to 1) and the squared sigmas (degenerate 1)."""
    if len(bad):
        w = area3d.copy()
        w[bad] = 0.0  # degenerate faces weigh nothing; neutral values keep every sum finite
        w /= w.sum()
    else:
        w = area3d / area3d.sum()
    s1sq, s2sq = sigma1 * sigma1, sigma2 * sigma2
    s1sq[bad] = s2sq[bad] = 1.0
    return w, s1sq, s2sq


def _wsum(w: np.ndarray, x: np.ndarray) -> float:
    """sum w x without BLAS (einsum's own loop): the same bits for any BLAS thread count."""
    return float(np.einsum("i,i->", w, x))


def _inverse_sums(w: np.ndarray, s1sq: np.ndarray, s2sq: np.ndarray) -> tuple[float, float]:
    """(sum w / s1^2, sum w / s2^2), one temporary for both."""
    t = np.divide(1.0, s1sq)
    b1 = _wsum(w, t)
    return b1, _wsum(w, np.divide(1.0, s2sq, out=t))


def _l2(k2: float, b1: float, b2: float) -> float:
    """Sander's L2 of the normalised map: sqrt(k^2 (sum w / s1^2 + sum w / s2^2) / 2)."""
    return math.sqrt(0.5 * k2 * (b1 + b2))


def l2_stretch(mesh: Mesh, *, texel_aspect: float = 1.0) -> float:
    """``measure(mesh)["l2_stretch"]`` without the rest (no chart topology): the same number."""
    pos, idx, tex = _check(mesh.positions, mesh.indices, mesh.uvs, texel_aspect)
    sv = _singulars(pos, idx, tex, texel_aspect, per_face=False)
    w, s1sq, s2sq = _weights(sv.area3d, sv.sigma1, sv.sigma2, sv.bad)
    return _l2(sv.k * sv.k, *_inverse_sums(w, s1sq, s2sq))


def l2_and_flips(positions: Any, indices: Any, uv: Any, *, texel_aspect: float = 1.0) -> dict[str, Any]:
    """``measure``'s l2_stretch, flipped_faces and faces, the same numbers; the chart topology
    only where the valid faces' UV areas have both signs (else no face opposes its chart)."""
    pos, idx, tex = _check(positions, indices, uv, texel_aspect)
    sv = _singulars(pos, idx, tex, texel_aspect, per_face=False)
    w, s1sq, s2sq = _weights(sv.area3d, sv.sigma1, sv.sigma2, sv.bad)
    valid = ~sv.degenerate
    flipped = 0
    if ((sv.area_uv < 0) & valid).any() and ((sv.area_uv > 0) & valid).any():
        topo = uv_topology(idx, weld_positions(pos), tex)
        flipped = int(flipped_faces(sv.area_uv, topo.chart_id, valid).sum())
    l2 = _l2(sv.k * sv.k, *_inverse_sums(w, s1sq, s2sq))
    return {"l2_stretch": l2, "flipped_faces": flipped, "faces": int(len(idx))}


def _summary(an: _Analysis) -> dict[str, Any]:
    f = an.faces
    bad = np.nonzero(f.degenerate)[0]
    w, s1sq, s2sq = _weights(f.area3d, f.sigma1, f.sigma2, bad)
    k = an.scale_k
    k2 = k * k
    # every sigma-hat statistic follows from four weighted sums of the raw sigmas
    a1, a2 = _wsum(w, s1sq), _wsum(w, s2sq)
    b1, b2 = _inverse_sums(w, s1sq, s2sq)
    del s1sq, s2sq
    big_k, ell = f.K, f.log_area
    mean_k = _wsum(w, big_k)
    kv, ellv, wv = _valid(big_k, bad), _valid(ell, bad), _valid(w, bad)
    s1_max = float(_valid(f.sigma1, bad).max())
    s2_min = float(_valid(f.sigma2, bad).min())
    p50, p95, p99 = weighted_percentile(kv, wv, [50, 95, 99])
    p5a, p95a = np.exp(weighted_percentile(ellv, wv, [5, 95]))  # exp is monotone
    t = np.multiply(ell, 0.5)  # one temporary for the sums below, same operations as written
    density = np.exp(t, out=t)  # sqrt(|alpha| / A) = k * exp(l / 2)
    d_mean = _wsum(w, density)
    density -= d_mean
    d_cv = math.sqrt(_wsum(w, np.square(density, out=density))) / d_mean
    mips = mean_k + _wsum(w, np.divide(1.0, big_k, out=t))
    mean_abs_log = _wsum(w, np.abs(ell, out=t))
    rms_log = math.sqrt(_wsum(w, np.multiply(ell, ell, out=t)))
    del t
    area_3d = float(f.area3d.sum())
    seam_length = float(an.seam_lengths.sum())
    packing = float(np.abs(an.area_uv_raw).sum()) if an.uv_in_unit_square else None
    return {
        "l2_stretch": _l2(k2, b1, b2),
        "linf_stretch": k / s2_min,
        "angle": {
            "mean": mean_k,
            "max": float(kv.max()),
            "p50": float(p50),
            "p95": float(p95),
            "p99": float(p99),
            "mips": mips,
        },
        "area": {
            "mean_abs_log": mean_abs_log,
            "rms_log": rms_log,
            "p5": float(p5a),
            "p95": float(p95a),
        },
        "symmetric_dirichlet": {
            "normalized": (a1 + a2) / k2 + k2 * (b1 + b2),
            "raw": a1 + a2 + b1 + b2,
        },
        "isometric": max(s1_max / k, k / s2_min),
        "flipped_faces": int(f.flipped.sum()),
        "zero_area_faces": int(len(bad)),
        "charts": int(an.n_charts),
        "seam_length": seam_length,
        "seam_length_normalized": seam_length / math.sqrt(area_3d / math.pi),
        "packing_efficiency": packing,
        "texel_density": {"mean": k * d_mean, "cv": d_cv},
        "faces": int(len(f.area3d)),
        "area_3d": area_3d,
        "scale_k": float(k),
    }


def measure(
    mesh_or_positions: Any,
    indices: Any = None,
    uv: Any = None,
    *,
    texel_aspect: float = 1.0,
    position_ids: Any = None,
) -> dict[str, Any]:
    """Distortion summary of a Mesh with uvs, or of raw (positions, indices, uv) arrays."""
    if isinstance(mesh_or_positions, Mesh):
        if indices is not None or uv is not None:
            raise TypeError("measure(mesh) takes no indices or uv; they come from the mesh")
        mesh = mesh_or_positions
        if mesh.uvs is None:
            raise InputError(f"metrics: mesh '{mesh.name}' has no UVs")
        positions, indices, uv = mesh.positions, mesh.indices, mesh.uvs
    else:
        positions = mesh_or_positions
        if indices is None or uv is None:
            raise TypeError("measure(positions, indices, uv) needs all three arrays")
    return _summary(_analyse(positions, indices, uv, texel_aspect, position_ids, per_face=False))


def measure_layout(mesh: Mesh, layout: UVLayout, *, texel_aspect: float = 1.0) -> dict[str, Any]:
    """Distortion summary of a UVLayout of ``mesh``; seams are welded by the layout's vmapping."""
    if len(layout.vmapping) and int(layout.vmapping.max()) >= mesh.n_vertices:
        raise InputError(f"metrics: layout vmapping points past mesh '{mesh.name}' vertices")
    positions = mesh.positions[layout.vmapping]
    return measure(
        positions,
        layout.indices,
        layout.uv,
        texel_aspect=texel_aspect,
        position_ids=layout.vmapping,
    )
