"""Distortion metrics: closed forms, the equirectangular sphere continuum, invariants, errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate, optimize

from texprep.errors import InputError
from texprep.geometry import rows as packed
from texprep.metrics import charts, jacobian
from texprep.metrics.distortion import (
    face_distortion,
    measure,
    measure_layout,
    weighted_percentile,
)
from texprep.types import Mesh, UVLayout

PHI = (1 + math.sqrt(5)) / 2
KEYS = {
    "l2_stretch",
    "linf_stretch",
    "angle",
    "area",
    "symmetric_dirichlet",
    "isometric",
    "flipped_faces",
    "zero_area_faces",
    "charts",
    "seam_length",
    "seam_length_normalized",
    "packing_efficiency",
    "texel_density",
    "faces",
    "area_3d",
    "scale_k",
}
# keys that must not change when positions or UVs are scaled uniformly
SCALE_FREE = [
    "l2_stretch",
    "linf_stretch",
    "angle",
    "area",
    "isometric",
    "flipped_faces",
    "zero_area_faces",
    "charts",
    "seam_length_normalized",
    "faces",
]


# ---------------------------------------------------------------- meshes with known maps
def grid(n: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Unit square in the z = 0 plane, n x n quads, two CCW triangles each."""
    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    pos = np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]
    ij = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = ij[:-1, :-1].ravel(), ij[:-1, 1:].ravel(), ij[1:, 1:].ravel(), ij[1:, :-1].ravel()
    return pos, np.r_[np.c_[a, b, c], np.c_[a, c, d]]


def cylinder(n: int, h: float, rows: int = 2):
    """Open n-sided prism of radius 1 and height h; the seam column is duplicated."""
    j = np.arange(n + 1)
    ang = 2 * np.pi * j / n
    z = np.linspace(0, h, rows + 1)
    a, zz = np.meshgrid(ang, z)
    pos = np.stack([np.cos(a), np.sin(a), zz], -1)
    pos[:, -1] = pos[:, 0]  # bit-equal seam copies (sin 2pi is not 0)
    pos = pos.reshape(-1, 3)
    ij = np.arange((rows + 1) * (n + 1)).reshape(rows + 1, n + 1)
    q = [ij[:-1, :-1].ravel(), ij[:-1, 1:].ravel(), ij[1:, 1:].ravel(), ij[1:, :-1].ravel()]
    idx = np.r_[np.c_[q[0], q[1], q[2]], np.c_[q[0], q[2], q[3]]]
    return pos, idx, a.ravel(), zz.ravel()


def uv_sphere(rows: int, cols: int):
    """Unit sphere on a (theta, phi) grid; u = phi / 2pi, v = theta / pi (poles repeated)."""
    t, p = np.meshgrid(
        np.linspace(0, np.pi, rows + 1), np.linspace(0, 2 * np.pi, cols + 1), indexing="ij"
    )
    pos = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
    pos[:, -1] = pos[:, 0]  # bit-equal seam copies
    pos[0], pos[-1] = pos[0, 0], pos[-1, 0]  # one pole position each
    pos = pos.reshape(-1, 3)
    uv = np.stack([p / (2 * np.pi), t / np.pi], -1).reshape(-1, 2)
    ij = np.arange((rows + 1) * (cols + 1)).reshape(rows + 1, cols + 1)
    a, b, c, d = ij[:-1, :-1].ravel(), ij[:-1, 1:].ravel(), ij[1:, 1:].ravel(), ij[1:, :-1].ravel()
    return pos, np.r_[np.c_[a, c, d], np.c_[a, b, c]], uv


def read_obj(path: Path) -> Mesh:
    """Minimal OBJ reader: one output vertex per distinct (v, vt) pair, triangles only."""
    v, vt, corners = [], [], []
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(s) for s in parts[1:4]])
        elif parts[0] == "vt":
            vt.append([float(s) for s in parts[1:3]])
        elif parts[0] == "f":
            corners.append([tuple(int(i) - 1 for i in c.split("/")[:2]) for c in parts[1:4]])
    pairs = np.array(corners).reshape(-1, 2)
    uniq, inv = np.unique(pairs, axis=0, return_inverse=True)
    return Mesh(np.array(v)[uniq[:, 0]], inv.reshape(-1, 3), uvs=np.array(vt)[uniq[:, 1]])


def close(a, b, rel=1e-9, abs_=1e-12):
    return a == pytest.approx(b, rel=rel, abs=abs_)


def flat(summary: dict, keys=None) -> dict:
    """Dotted keys -> numbers, for pytest.approx (which does not nest)."""
    out = {}
    for k, v in summary.items():
        if keys is None or k in keys:
            if isinstance(v, dict):
                out.update({f"{k}.{kk}": vv for kk, vv in v.items()})
            else:
                out[k] = v
    return out


def walk(obj):
    """Every number in a nested summary."""
    if isinstance(obj, dict):
        for v in obj.values():
            yield from walk(v)
    elif obj is not None:
        yield obj


# ---------------------------------------------------------------- jacobian.py
def test_closed_form_svd_matches_numpy():
    rng = np.random.default_rng(1)
    m = rng.normal(size=(2000, 2, 2))
    m[:5] = [
        [[2, 0], [0, 1]],
        [[1, 1], [0, 1]],
        [[0, 0], [0, 0]],
        [[1, 2], [2, 4]],
        [[0, -3], [1, 0]],
    ]
    j = jacobian.Jacobians(m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1])
    s1, s2 = jacobian.singular_values(j)
    ref = np.linalg.svd(m, compute_uv=False)
    np.testing.assert_allclose(s1, ref[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(s2, ref[:, 1], rtol=1e-9, atol=1e-12)
    assert s2[3] == 0.0  # rank-one matrix


def test_face_jacobian_equals_linear_map_restricted_to_the_plane():
    rng = np.random.default_rng(2)
    p = rng.normal(size=(500, 3, 3))
    a = rng.normal(size=(500, 2, 3))  # uv = A p, so J is A restricted to the triangle plane
    uv = np.einsum("fij,fkj->fki", a, p)
    e, f = (p[:, 1] - p[:, 0]).T, (p[:, 2] - p[:, 0]).T
    frames = jacobian.face_frames(e, f)
    j = jacobian.jacobians(frames, (uv[:, 1] - uv[:, 0]).T, (uv[:, 2] - uv[:, 0]).T)
    s1, s2 = jacobian.singular_values(j)
    basis, _ = np.linalg.qr(np.stack([e.T, f.T], -1))  # orthonormal basis of each plane
    ref = np.linalg.svd(a @ basis, compute_uv=False)
    np.testing.assert_allclose(s1, ref[:, 0], rtol=1e-8)
    np.testing.assert_allclose(s2, ref[:, 1], rtol=1e-7)
    np.testing.assert_allclose(frames.area, 0.5 * np.linalg.norm(np.cross(e.T, f.T), axis=1))


def test_face_frames_and_jacobians_satisfy_their_definitions():
    """Frames are the triangle's own 2D coordinates (lengths and area kept, y2 >= 0), and J maps
    them onto the uv edges; checked by what they mean, not by re-typing the kernels."""
    rng = np.random.default_rng(3)
    e, f = rng.normal(size=(2, 3, 1000))
    e[:, :3] = 0.0  # zero-length edge
    d1, d2 = rng.normal(size=(2, 2, 1000))
    fr = jacobian.face_frames(e, f)
    ok = np.linalg.norm(e, axis=0) > 0
    np.testing.assert_allclose(fr.x1, np.linalg.norm(e, axis=0), rtol=1e-12)
    np.testing.assert_allclose((fr.x2**2 + fr.y2**2)[ok], np.sum(f * f, axis=0)[ok], rtol=1e-9)
    np.testing.assert_allclose(((fr.x1 - fr.x2) ** 2 + fr.y2**2)[ok], np.sum((f - e) ** 2, axis=0)[ok], rtol=1e-9)
    assert (fr.y2 >= 0).all() and np.isfinite(fr).all() and (fr.x1[~ok] == 0).all()
    np.testing.assert_allclose(fr.area, 0.5 * np.linalg.norm(np.cross(e.T, f.T), axis=1), rtol=1e-12)
    # a triangle with e along +x in the xy plane is its own frame, before and after a rigid motion
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    tri_e, tri_f = np.array([2.0, 0, 0]), np.array([0.5, 1.5, 0])
    moved = jacobian.face_frames((q @ tri_e)[:, None], (q @ tri_f)[:, None])
    np.testing.assert_allclose([v[0] for v in moved], [2.0, 0.5, 1.5, 1.5], rtol=1e-12, atol=1e-12)
    j = jacobian.jacobians(fr, d1, d2)
    jm = np.stack([np.stack([j.a, j.b], -1), np.stack([j.c, j.d], -1)], -2)  # (F, 2, 2)
    np.testing.assert_allclose(np.einsum("fij,fj->fi", jm, np.c_[fr.x1, 0 * fr.x1])[ok], d1.T[ok], atol=1e-9)
    np.testing.assert_allclose(np.einsum("fij,fj->fi", jm, np.c_[fr.x2, fr.y2])[ok], d2.T[ok], atol=1e-9)
    assert np.isfinite(jm).all()  # degenerate faces stay finite (the caller masks them)
    np.testing.assert_array_equal(jacobian.sigma1(j), jacobian.singular_values(j)[0])


# ---------------------------------------------------------------- closed forms
def test_planar_stretch_u_equals_2x():
    pos, idx = grid()
    r = measure(pos, idx, np.c_[2 * pos[:, 0], pos[:, 1]])
    assert close(r["l2_stretch"], 1.118034, rel=1e-6) and close(r["l2_stretch"], math.sqrt(1.25))
    assert close(r["linf_stretch"], math.sqrt(2))
    for key in ("mean", "max", "p50", "p95", "p99"):
        assert close(r["angle"][key], 2.0)
    assert close(r["angle"]["mips"], 2.5)
    assert close(r["area"]["mean_abs_log"], 0.0) and close(r["area"]["rms_log"], 0.0)
    assert close(r["area"]["p5"], 1.0) and close(r["area"]["p95"], 1.0)
    # sigma = (2, 1), k = sqrt 2, sigma-hat = (sqrt 2, 1 / sqrt 2)
    assert close(r["scale_k"], math.sqrt(2))
    assert close(r["symmetric_dirichlet"]["normalized"], 5.0)
    assert close(r["symmetric_dirichlet"]["raw"], 4 + 1 + 0.25 + 1)
    assert close(r["isometric"], math.sqrt(2))
    assert close(r["texel_density"]["mean"], math.sqrt(2)) and close(r["texel_density"]["cv"], 0.0)
    assert (r["charts"], r["flipped_faces"], r["zero_area_faces"], r["seam_length"]) == (
        1,
        0,
        0,
        0.0,
    )
    assert r["packing_efficiency"] is None  # u reaches 2: not one atlas
    assert r["faces"] == 32 and close(r["area_3d"], 1.0)


def test_shear_gives_golden_ratio_squared():
    pos, idx = grid()
    r = measure(pos, idx, np.c_[pos[:, 0] + pos[:, 1], pos[:, 1]])
    # J = [[1, 1], [0, 1]]: sigma = (phi, 1 / phi), det 1
    assert close(r["angle"]["mean"], PHI**2) and close(r["angle"]["mean"], 2.618034, rel=1e-6)
    assert close(r["angle"]["mips"], 3.0)
    assert close(r["l2_stretch"], math.sqrt(1.5))
    assert close(r["linf_stretch"], PHI)
    assert close(r["scale_k"], 1.0) and close(r["area"]["rms_log"], 0.0)


def test_identity_is_optimal_and_packs_the_unit_square():
    pos, idx = grid()
    r = measure(pos, idx, pos[:, :2])
    for key in ("l2_stretch", "linf_stretch", "isometric"):
        assert close(r[key], 1.0)
    assert close(r["angle"]["mips"], 2.0) and close(r["symmetric_dirichlet"]["normalized"], 4.0)
    assert close(r["packing_efficiency"], 1.0)
    assert close(measure(pos, idx, 0.5 * pos[:, :2])["packing_efficiency"], 0.25)


def test_texel_aspect_scales_u():
    pos, idx = grid()
    wide = measure(pos, idx, pos[:, :2], texel_aspect=2.0)  # 2:1 texture, u = x
    assert close(wide["angle"]["mean"], 2.0) and close(wide["l2_stretch"], math.sqrt(1.25))
    square = measure(pos, idx, np.c_[pos[:, 0] / 2, pos[:, 1]], texel_aspect=2.0)
    assert close(square["angle"]["max"], 1.0) and close(square["l2_stretch"], 1.0)
    fd = face_distortion(pos, idx, pos[:, :2], texel_aspect=2.0)
    assert close(fd.area_uv.sum(), 2.0)  # areas are in aspect-corrected units


@pytest.mark.parametrize("n,h", [(6, 1.0), (12, 2.5), (64, 0.5)])
def test_cylinder_normalised_map(n, h):
    pos, idx, ang, z = cylinder(n, h)
    r = measure(pos, idx, np.c_[ang / (2 * np.pi), z / h])
    perimeter = 2 * n * math.sin(math.pi / n)
    assert perimeter > h
    assert close(r["angle"]["mean"], perimeter / h) and close(r["angle"]["max"], perimeter / h)
    assert close(r["area"]["mean_abs_log"], 0.0, abs_=1e-12)
    assert close(r["area"]["p5"], 1.0) and close(r["area"]["p95"], 1.0)
    assert close(r["texel_density"]["cv"], 0.0, abs_=1e-9)
    # the duplicated seam column: one vertical seam of length h, one chart, unit-square atlas
    assert r["charts"] == 1 and close(r["seam_length"], h)
    assert close(r["seam_length_normalized"], h / math.sqrt(perimeter * h / math.pi))
    assert close(r["packing_efficiency"], 1.0)


@pytest.mark.parametrize("n", [3, 8, 40])
def test_cylinder_world_units_is_arc_over_chord(n):
    pos, idx, ang, z = cylinder(n, 3.0)
    r = measure(pos, idx, np.c_[ang, z])
    arc_over_chord = (math.pi / n) / math.sin(math.pi / n)
    assert close(r["angle"]["mean"], arc_over_chord) and close(r["angle"]["p99"], arc_over_chord)
    assert r["packing_efficiency"] is None


# ---------------------------------------------------------------- the equirectangular sphere
def sphere_continuum() -> dict[str, float]:
    """Continuum values for u = phi / 2pi, v = theta / pi (derivations in docs/metrics.md)."""
    w = lambda t: 0.5 * np.sin(t)  # noqa: E731 - area weight density on [0, pi]
    ell = lambda t: np.log(2 / (np.pi * np.sin(t)))  # noqa: E731
    big_k = lambda t: np.maximum(2 * np.sin(t), 1 / (2 * np.sin(t)))  # noqa: E731

    def quad(fn):
        return integrate.quad(
            lambda t: w(t) * fn(t), 0, np.pi, points=[np.pi / 6, 5 * np.pi / 6], limit=200
        )[0]

    def k_cdf(x):  # area fraction with K <= x (x >= 1), from the cos-theta distribution
        lo, hi = 1 / (2 * x), min(1.0, x / 2)
        return math.sqrt(1 - lo**2) - math.sqrt(1 - hi**2)

    def k_quantile(p):
        return (
            1 / (2 * math.sqrt(1 - p**2))
            if p >= math.sqrt(15) / 4
            else optimize.brentq(lambda x: k_cdf(x) - p, 1.0, 2.0, xtol=1e-14)
        )

    mean_density = math.sqrt(2) / (2 * math.pi) * quad(lambda t: 1 / np.sqrt(np.sin(t)))
    return {
        "l2_stretch": math.sqrt(11 * math.pi / 24),
        "linf_stretch": math.sqrt(math.pi),
        "angle.mean": 5 * math.pi / 12 + math.sqrt(3) / 4,
        "angle.mips": 3 * math.pi / 4,
        "angle.p50": k_quantile(0.50),
        "angle.p95": k_quantile(0.95),
        "angle.p99": k_quantile(0.99),
        "area.mean_abs_log": quad(lambda t: np.abs(ell(t))),
        "area.rms_log": math.sqrt(quad(lambda t: ell(t) ** 2)),
        "area.p5": 2 / (math.pi * math.sqrt(1 - 0.05**2)),
        "area.p95": 2 / (math.pi * math.sqrt(1 - 0.95**2)),
        "texel_density.mean": mean_density,
        "texel_density.cv": math.sqrt(1 / (4 * math.pi) - mean_density**2) / mean_density,
        "_check_mean_K": quad(big_k),
    }


def test_sphere_continuum_integrals_agree_with_closed_forms():
    c = sphere_continuum()
    assert close(c["_check_mean_K"], c["angle.mean"], rel=1e-10)
    assert close(c["angle.p99"], 1 / (2 * math.sqrt(1 - 0.99**2)))


# relative error allowed at rows = 256; tail statistics converge slowly (docs/metrics.md)
SPHERE_TOL = {"angle.p99": 0.05, "texel_density.cv": 0.03, "area.mean_abs_log": 0.01}
FIRST_ORDER = [
    "l2_stretch",
    "linf_stretch",
    "angle.mean",
    "angle.mips",
    "area.mean_abs_log",
    "area.rms_log",
    "area.p5",
    "texel_density.cv",
]


def test_equirectangular_sphere_converges_to_the_continuum():
    want = {k: v for k, v in sphere_continuum().items() if not k.startswith("_")}
    errors: dict[str, list[float]] = {}
    for rows in (32, 64, 128, 256):
        cols = 2 * rows
        pos, idx, uv = uv_sphere(rows, cols)
        r = measure(pos, idx, uv)
        assert r["zero_area_faces"] == 2 * cols  # one collapsed triangle per pole quad
        assert r["charts"] == 1 and r["flipped_faces"] == 0
        # seams: the meridian and every pole spoke (its two sides have different pole UVs)
        chord = 2 * math.sin(math.pi / (2 * rows))
        assert close(r["seam_length"], (rows + 2 * (cols - 1)) * chord, rel=1e-12)
        for name, value in want.items():
            group, _, key = name.partition(".")
            got = r[group][key] if key else r[group]
            errors.setdefault(name, []).append(abs(got - value) / value)
    for name, err in errors.items():
        assert err[-1] < SPHERE_TOL.get(name, 0.005), (name, err)
    for name in FIRST_ORDER:  # halving the spacing at least nearly halves the error
        err = errors[name]
        assert err[3] < 0.6 * err[2] < 0.36 * err[1], (name, err)


# ---------------------------------------------------------------- percentiles
def test_weighted_percentile_equal_weights_is_hazen():
    rng = np.random.default_rng(3)
    v = rng.normal(size=101)
    q = [0, 5, 50, 95, 99, 100]
    np.testing.assert_allclose(
        weighted_percentile(v, np.full(101, 0.3), q), np.percentile(v, q, method="hazen")
    )


def test_weighted_percentile_weights_count():
    # weights 1 and 3: cumulative midpoints 1/8 and 5/8, the median interpolates to 3/4
    assert close(float(weighted_percentile(np.array([1.0, 0.0]), np.array([3.0, 1.0]), 50)), 0.75)


# ---------------------------------------------------------------- charts, seams, flips
def test_mirrored_chart_is_not_flipped_but_a_folded_face_is():
    pos, idx = grid(4)
    uv = pos[:, :2].copy()
    assert measure(pos, idx, np.c_[-uv[:, 0], uv[:, 1]])["flipped_faces"] == 0
    corner = 4  # vertex (1, 0) belongs to exactly one triangle (a, b, c with b = corner)
    assert np.count_nonzero(idx == corner) == 1
    folded = uv.copy()
    folded[corner] = [0.5, 0.5]  # reflected across that triangle's opposite edge
    for sign in (1, -1):
        fd = face_distortion(pos, idx, np.c_[sign * folded[:, 0], folded[:, 1]])
        assert fd.flipped.sum() == 1 and fd.flipped[np.nonzero(idx == corner)[0][0]]


def test_two_charts_seam_and_per_chart_majority():
    pos, idx = grid(2)
    left = pos[:, 0] <= 0.5
    right_faces = pos[idx, 0].mean(axis=1) > 0.5
    # split the vertices on x = 0.5: right faces use copies with a mirrored, shifted UV
    n = len(pos)
    mid = np.nonzero(np.isclose(pos[:, 0], 0.5))[0]
    copy = {int(m): n + i for i, m in enumerate(mid)}
    pos2 = np.r_[pos, pos[mid]]
    idx2 = idx.copy()
    for f in np.nonzero(right_faces)[0]:
        idx2[f] = [copy.get(int(v), int(v)) for v in idx[f]]
    uv = np.where(left[:, None], pos[:, :2], np.c_[3 - pos[:, 0], pos[:, 1]])
    uv2 = np.r_[uv, np.c_[3 - pos[mid, 0], pos[mid, 1]]]
    r = measure(pos2, idx2, uv2)
    assert r["charts"] == 2 and r["flipped_faces"] == 0  # the right chart is mirrored
    assert close(r["seam_length"], 1.0) and close(r["seam_length_normalized"], math.sqrt(math.pi))
    fd = face_distortion(pos2, idx2, uv2)
    assert len(set(fd.chart_id[right_faces])) == 1 and len(set(fd.chart_id[~right_faces])) == 1


def test_unwelded_mesh_is_welded_by_value():
    pos, idx = grid(3)
    uv = pos[:, :2]
    soup = idx.reshape(-1)  # every corner its own vertex: same surface, same charts
    r = measure(pos[soup], np.arange(len(soup)).reshape(-1, 3), uv[soup])
    assert r["charts"] == 1 and r["seam_length"] == 0.0


def test_non_manifold_edge():
    # three triangles on the edge (0,0,0)-(1,0,0); the third carries other UVs there
    pos = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1.0]])
    idx = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    uv = pos[:, :2].copy()
    uv[4] = [0.5, 2.0]
    r = measure(pos, idx, uv)
    assert r["charts"] == 1 and r["seam_length"] == 0.0  # shared UV edge on all three sides
    pos2 = np.r_[pos, pos[:2]]
    idx2 = np.array([[0, 1, 2], [1, 0, 3], [5, 6, 4]])
    uv2 = np.r_[uv, [[5.0, 5.0], [6.0, 5.0]]]
    r2 = measure(pos2, idx2, uv2)
    assert r2["charts"] == 2 and close(r2["seam_length"], 1.0)  # counted once


def topology_cases():
    rng = np.random.default_rng(0)
    pos = rng.integers(0, 5, (300, 3)).astype(float)  # coincident points weld
    uv = rng.integers(0, 3, (300, 2)) / 3.0
    idx = rng.integers(0, 300, (2000, 3))  # non-manifold and collapsed edges
    yield pos, idx, uv
    pos, idx, ang, z = cylinder(6, 1.0)
    yield pos, idx, np.c_[ang, z]


def test_uv_topology_without_packed_sort_is_identical(monkeypatch):
    for pos, idx, uv in topology_cases():
        pid = charts.weld_positions(pos)
        fast = charts.uv_topology(idx, pid, uv)
        monkeypatch.setattr(packed, "sort_with_index", lambda key, key_bits, consume=False: None)
        slow = charts.uv_topology(idx, pid, uv)
        monkeypatch.undo()
        assert fast.n_charts == slow.n_charts and len(fast.seam_a) > 0
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_array_equal(a, b)


def test_seams_are_distinct_welded_edges_with_differing_sides():
    for pos, idx, uv in topology_cases():
        pid = charts.weld_positions(pos)
        topo = charts.uv_topology(idx, pid, uv)
        ends = np.sort(np.c_[pid[topo.seam_a], pid[topo.seam_b]], axis=1)
        assert len(np.unique(ends, axis=0)) == len(ends)  # each seam edge once
        assert (ends[:, 0] != ends[:, 1]).all()  # never a collapsed edge
        # brute force: the welded edges with two or more sides and differing UV pairs
        sides: dict = {}
        uv_key = [tuple(x) for x in np.c_[pid, uv + 0.0]]
        for tri in idx:
            for e in range(3):
                a, b = tri[e], tri[(e + 1) % 3]
                if pid[a] != pid[b]:
                    edge = tuple(sorted((pid[a], pid[b])))
                    sides.setdefault(edge, set()).add(frozenset((uv_key[a], uv_key[b])))
        counts = {}
        for tri in idx:
            for e in range(3):
                a, b = tri[e], tri[(e + 1) % 3]
                edge = tuple(sorted((pid[a], pid[b])))
                counts[edge] = counts.get(edge, 0) + 1
        want = {e for e, s in sides.items() if counts[e] >= 2 and len(s) > 1}
        assert {tuple(e) for e in ends.tolist()} == want


def reference_topology(idx, pid, uv):
    """uv_topology by its definition, with dictionaries and a union-find over faces.

    Charts: faces joined across a side whose two ends carry the same UV vertices (not collapsed
    in 3D), numbered by their first face. Seams: welded edges of two or more sides whose UV
    pairs differ, in position-pair key order, each named by the side before the first change
    of UV pair along its sides in half-edge order (by UV pair, then half-edge, on edges of three
    or more sides).
    """
    idx = np.asarray(idx)
    n_faces, n_pos = len(idx), int(pid.max()) + 1
    ub = packed.bits(uv)
    uv_id = packed.group_rows(pid, ub[:, 0], ub[:, 1]).ids
    parent = list(range(n_faces))

    def root(f):
        while parent[f] != f:
            parent[f] = parent[parent[f]]
            f = parent[f]
        return f

    by_uv, by_pos = {}, {}
    for h in range(3 * n_faces):
        f, e = divmod(h, 3)
        a, b = idx[f, e], idx[f, (e + 1) % 3]
        if pid[a] == pid[b]:
            continue  # collapsed in 3D: joins nothing, never a seam
        uv_pair = (min(uv_id[a], uv_id[b]), max(uv_id[a], uv_id[b]))
        by_uv.setdefault(uv_pair, []).append(f)
        by_pos.setdefault((min(pid[a], pid[b]), max(pid[a], pid[b])), []).append((uv_pair, h))
    for faces in by_uv.values():
        for f in faces[1:]:
            parent[root(f)] = root(faces[0])
    labels, chart = {}, np.empty(n_faces, dtype=np.int64)
    for f in range(n_faces):
        chart[f] = labels.setdefault(root(f), len(labels))
    seams = []
    for _, sides in sorted(by_pos.items(), key=lambda kv: kv[0][0] * n_pos + kv[0][1]):
        if len(sides) >= 2 and len({s[0] for s in sides}) > 1:
            sides = sorted(sides) if len(sides) > 2 else sorted(sides, key=lambda s: s[1])
            seams.append(next(s[1] for s, t in zip(sides[:-1], sides[1:], strict=True) if s[0] != t[0]))
    seam_h = np.array(seams, dtype=np.int64)
    corners = idx.reshape(-1)
    nxt = seam_h - seam_h % 3 + (seam_h % 3 + 1) % 3
    return chart, len(labels), corners[seam_h], corners[nxt]


def reference_cases(data_dir):
    yield from topology_cases()
    yield uv_sphere(8, 16)
    rng = np.random.default_rng(5)
    for trial in range(40):  # few distinct values: shared points, non-manifold and collapsed sides
        n = int(rng.integers(3, 120))
        pos = rng.integers(-1, 2, size=(n, 3)) * rng.choice([1.0, -1.0], size=(n, 3))
        uv = rng.integers(0, 2 + trial % 3, size=(n, 2)) * rng.choice([1.0, -1.0], size=(n, 2))
        yield pos, rng.integers(0, n, size=(int(rng.integers(1, 150)), 3)), uv
    pos, idx = grid(3)  # a fin: a third face on a UV edge of the grid, sharing its UVs
    fin = np.r_[pos, [[0.5, 0.0, 1.0]]]
    yield fin, np.r_[idx, [[0, 1, len(pos)]]], np.r_[pos[:, :2], [[0.5, -1.0]]]
    spot = read_obj(data_dir / "models" / "spot" / "spot_triangulated.obj")
    yield spot.positions, spot.indices, spot.uvs


def test_uv_topology_is_its_definition(data_dir, monkeypatch):
    kinds = []
    real = charts._components
    monkeypatch.setattr(charts, "_components", lambda nbr, sym: kinds.append(sym) or real(nbr, sym))
    for k, (pos, idx, uv) in enumerate(reference_cases(data_dir)):
        pid = charts.weld_positions(np.asarray(pos, dtype=float))
        got = charts.uv_topology(np.asarray(idx), pid, np.asarray(uv, dtype=float))
        chart, n_charts, seam_a, seam_b = reference_topology(idx, pid, uv)
        assert got.n_charts == n_charts, k
        np.testing.assert_array_equal(got.chart_id, chart)
        np.testing.assert_array_equal(got.seam_a, seam_a)
        np.testing.assert_array_equal(got.seam_b, seam_b)
    assert True in kinds and False in kinds  # both graph paths: symmetric and UV sides of 3+ faces


def test_uv_topology_without_the_private_scipy_search_is_identical(data_dir, monkeypatch):
    import types

    import scipy.sparse.csgraph

    cases = list(reference_cases(data_dir))
    fast = [charts.uv_topology(np.asarray(i), charts.weld_positions(np.asarray(p, dtype=float)), uv + 0.0)
            for p, i, uv in cases]

    # the routine gone (AttributeError): the public connected_components gives the same charts
    monkeypatch.setattr(scipy.sparse.csgraph, "_traversal", types.SimpleNamespace())
    for (p, i, uv), want in zip(cases, fast, strict=True):
        got = charts.uv_topology(np.asarray(i), charts.weld_positions(np.asarray(p, dtype=float)), uv + 0.0)
        assert got.n_charts == want.n_charts
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)


def test_l2_and_flips_are_the_measures_figures(data_dir):
    from texprep.metrics.distortion import l2_and_flips

    both_signs = one_sign = 0
    cases = list(random_map_cases(data_dir)) + [("sphere", *uv_sphere(16, 32))]
    for name, pos, idx, uv in cases:
        for aspect in (1.0, 2.5):
            want = measure(pos, idx, uv, texel_aspect=aspect)
            got = l2_and_flips(pos, idx, uv, texel_aspect=aspect)
            assert got == {k: want[k] for k in ("l2_stretch", "flipped_faces", "faces")}, name
            area = face_distortion(pos, idx, uv).area_uv
            mixed = (area < 0).any() and (area > 0).any()
            both_signs += mixed and want["flipped_faces"] > 0
            one_sign += not mixed
    assert both_signs and one_sign  # the topology path and the shortcut both ran


def test_weighted_percentile_is_the_interpolation_over_every_sorted_value():
    rng = np.random.default_rng(9)
    for trial in range(300):
        n = int(rng.integers(1, 400))
        values = rng.integers(0, 1 + trial % 7, n) * 0.5 if trial % 2 else rng.normal(size=n)  # ties
        weights = rng.choice([1e-20, 0.3, 1.0, 2.0], n)  # tiny weights tie cumulative positions
        order = np.argsort(values)
        w = weights[order]
        c = np.cumsum(w)
        mid = (c - 0.5 * w) / c[-1]
        q = np.r_[0.0, 100.0, rng.uniform(0, 100, 4), 100.0 * mid[rng.integers(0, n, 3)]]
        want = np.interp(q / 100.0, mid, values[order])
        np.testing.assert_array_equal(weighted_percentile(values, weights, q), want)
        assert weighted_percentile(values, weights, float(q[2])) == want[2]


def test_packing_counts_only_the_uvs_faces_use():
    pos, idx = grid(3)
    inside = measure(pos, idx, pos[:, :2])
    # an unused vertex with UVs outside the unit square changes nothing
    far = measure(np.r_[pos, [[9.0, 9.0, 9.0]]], idx, np.r_[pos[:, :2], [[5.0, -2.0]]])
    assert far == inside and inside["packing_efficiency"] == pytest.approx(1.0)
    outside = measure(pos, idx, pos[:, :2] * 1.5)  # a used UV beyond 1: no packing figure
    assert outside["packing_efficiency"] is None


def test_float32_positions_measure_as_float64_ones(data_dir, monkeypatch):
    from texprep.metrics import distortion

    spot = read_obj(data_dir / "models" / "spot" / "spot_triangulated.obj")
    narrowed = []
    real = distortion._narrow
    monkeypatch.setattr(distortion, "_narrow", lambda rows: narrowed.append(real(rows)) or narrowed[-1])
    cases = [(spot.positions.astype(np.float32).astype(float), spot.uvs.astype(np.float32).astype(float)),
             (spot.positions, spot.uvs), (np.r_[spot.positions, [[1e300, 0, 0]]], np.r_[spot.uvs, [[0, 0]]])]
    fast = [(measure(p, spot.indices, uv), face_distortion(p, spot.indices, uv)) for p, uv in cases]
    kinds = {r.dtype.name for rows in narrowed for r in rows}
    monkeypatch.setattr(distortion, "_narrow", lambda rows: [np.ascontiguousarray(r) for r in rows])
    for (p, uv), (m, fd) in zip(cases, fast, strict=True):  # the reference: float64 all the way
        assert measure(p, spot.indices, uv) == m
        ref = face_distortion(p, spot.indices, uv)
        for field in ("area3d", "area_uv", "sigma1", "sigma2", "K", "log_area", "stretch"):
            np.testing.assert_array_equal(getattr(fd, field), getattr(ref, field), err_msg=field)
    assert kinds == {"float32", "float64"}


# ---------------------------------------------------------------- layouts and meshes
def test_measure_layout_welds_by_vmapping():
    n, h = 8, 1.0
    pos, idx, ang, z = cylinder(n, h, rows=1)
    vmap = np.where(
        np.arange(len(pos)) % (n + 1) == n, np.arange(len(pos)) - n, np.arange(len(pos))
    )
    source = Mesh(pos, vmap[idx])
    layout = UVLayout(np.c_[ang / (2 * np.pi), z / h], idx, vmap, "test", np.zeros(len(idx), int))
    r = measure_layout(source, layout)
    assert r["charts"] == 1 and close(r["seam_length"], h)
    raw = measure(pos, idx, layout.uv)
    assert flat(raw, SCALE_FREE) == pytest.approx(flat(r, SCALE_FREE))
    # positions that merely coincide are not welded when the layout says otherwise
    apart = UVLayout(layout.uv, idx, np.arange(len(pos)), "test", layout.chart_ids)
    assert measure_layout(Mesh(pos, idx), apart)["seam_length"] == 0.0


def test_mesh_and_arrays_agree(data_dir):
    mesh = read_obj(data_dir / "models" / "spot" / "spot_triangulated.obj")
    r = measure(mesh)
    assert r == measure(mesh.positions, mesh.indices, mesh.uvs)
    assert set(r) == KEYS
    json.dumps(r, allow_nan=False)
    assert all(type(v) in (float, int) for v in walk(r))
    assert r["faces"] == 5856 and r["zero_area_faces"] == 0
    # Spot's atlas: 13 UV islands, one folded face, u dips below 0 (so no packing figure)
    assert r["charts"] == 13 and r["flipped_faces"] == 1 and r["packing_efficiency"] is None
    assert r["l2_stretch"] > 1 and r["angle"]["p50"] < r["angle"]["p95"] < r["angle"]["p99"]
    assert r["area"]["p5"] < 1 < r["area"]["p95"] and r["seam_length"] > 0


# ---------------------------------------------------------------- invariants
def random_map_cases(data_dir):
    rng = np.random.default_rng(4)
    pos, idx = grid(6)
    pos[:, 2] = rng.normal(scale=0.2, size=len(pos))
    yield "random", pos, idx, rng.normal(size=(len(pos), 2))
    for name in ("spot/spot_triangulated.obj", "punctured-torus.obj"):
        m = read_obj(data_dir / "models" / name)
        yield name, m.positions, m.indices, m.uvs


def test_normalised_area_ratio_has_unit_mean(data_dir):
    for name, pos, idx, uv in random_map_cases(data_dir):
        fd = face_distortion(pos, idx, uv)
        ok = ~fd.degenerate
        w = fd.area3d[ok] / fd.area3d[ok].sum()
        assert close(float(w @ np.exp(fd.log_area[ok])), 1.0, rel=1e-12), name
        assert np.allclose(fd.sigma1 * fd.sigma2, np.abs(fd.area_uv) / fd.area3d, rtol=1e-10)
        assert (fd.sigma1 >= fd.sigma2).all() and (fd.K >= 1).all()


def test_scale_and_rotation_invariance(data_dir):
    q, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))
    for name, pos, idx, uv in random_map_cases(data_dir):
        base = measure(pos, idx, uv)
        for p2, uv2 in ((pos * 7.5, uv), (pos, uv * 0.01), (pos @ q.T * 0.2, uv * 3)):
            other = measure(p2, idx, uv2)
            for key in SCALE_FREE:
                assert other[key] == pytest.approx(base[key], rel=1e-7), (name, key)


# ---------------------------------------------------------------- degenerate input
def test_degenerate_faces_are_counted_and_excluded():
    pos, idx = grid(4)
    uv = np.c_[2 * pos[:, 0], pos[:, 1]]
    clean = measure(pos, idx, uv)
    # a 3D-collinear face (with UV area) and a UV-collinear face (with 3D area)
    pos2 = np.r_[pos, [[2, 0, 0], [3, 0, 0], [4, 0, 0], [2, 2, 0], [3, 2, 1], [4, 2, 0]]]
    uv2 = np.r_[uv, [[5, 0], [6, 0], [5, 1], [7, 0], [8, 0], [9, 0]]]
    n = len(pos)
    idx2 = np.r_[idx, [[n, n + 1, n + 2], [n + 3, n + 4, n + 5]]]
    r = measure(pos2, idx2, uv2)
    assert r["zero_area_faces"] == 2 and r["faces"] == clean["faces"] + 2
    for key in (
        "l2_stretch",
        "linf_stretch",
        "angle",
        "area",
        "symmetric_dirichlet",
        "isometric",
        "texel_density",
        "scale_k",
    ):
        assert r[key] == pytest.approx(clean[key], rel=1e-12), key
    assert all(math.isfinite(v) for v in walk(r))
    fd = face_distortion(pos2, idx2, uv2)
    assert fd.degenerate[-2:].all() and not fd.degenerate[:-2].any()
    for field in ("sigma1", "sigma2", "sigma1_hat", "sigma2_hat", "K", "log_area", "stretch"):
        assert np.isfinite(getattr(fd, field)).all(), field
    assert not fd.flipped[-2:].any()


def test_edge_case_models(data_dir):
    edge = data_dir / "models" / "xatlas-edge-cases"
    text = (edge / "degenerate_edge.obj").read_text()
    v = np.array(
        [[float(s) for s in ln.split()[1:]] for ln in text.splitlines() if ln.startswith("v ")]
    )
    idx = np.array([[1, 4, 3], [1, 1, 4]]) - 1  # the file's faces
    r = measure(v, idx, v[:, [0, 2]])
    assert r["zero_area_faces"] == 1 and r["faces"] == 2 and close(r["l2_stretch"], 1.0)
    zero = (edge / "zero_area_face.obj").read_text()
    v0 = np.array(
        [[float(s) for s in ln.split()[1:]] for ln in zero.splitlines() if ln.startswith("v ")]
    )
    with pytest.raises(InputError, match="zero total surface area"):
        measure(v0, [[1, 0, 2]], v0[:, :2] + [[0, 0], [1, 0], [0, 1]])


def test_bad_input_raises_input_error():
    pos, idx = grid(2)
    uv = pos[:, :2].copy()
    uv[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        measure(pos, idx, uv)
    with pytest.raises(InputError, match="NaN"):
        face_distortion(pos, idx, uv)
    with pytest.raises(InputError, match="zero total surface area"):
        measure(np.zeros_like(pos), idx, pos[:, :2])
    with pytest.raises(InputError, match="zero total area"):
        measure(pos, idx, np.zeros((len(pos), 2)))
    with pytest.raises(InputError, match="no UVs"):
        measure(Mesh(pos, idx))
    with pytest.raises(InputError):
        measure(pos, idx + 100, pos[:, :2])
    with pytest.raises(InputError):
        measure(pos, idx, pos[:, :2], texel_aspect=0.0)
    err = None
    try:
        measure(pos, idx, uv)
    except InputError as exc:
        err = exc
    assert err is not None and err.exit_code == 2 and "\n" not in str(err)


@pytest.mark.parametrize("model, method, aspect", [("max-planck.obj", "spherical", 1.0), ("gazebo.obj", "box", 1.0),
                                                   ("suzanne.obj", "cylindrical", 2.0)])
def test_l2_stretch_alone_is_the_measures_figure(data_dir, model, method, aspect):
    from texprep.geometry.io import load_mesh
    from texprep.geometry.unwrap import UnwrapOptions, project
    from texprep.metrics.distortion import l2_stretch, measure

    mesh = load_mesh(data_dir / "models" / model)
    lay = project(mesh, UnwrapOptions(method=method))
    uv = lay.uv.copy()
    uv[lay.indices[:3].ravel()] = uv[lay.indices[0, 0]]  # a few faces with zero UV area: degenerate
    out = Mesh(mesh.positions[lay.vmapping], lay.indices, uvs=uv, name=model)
    want = measure(out, texel_aspect=aspect)["l2_stretch"]
    assert l2_stretch(out, texel_aspect=aspect) == want and want > 1.0


BLAS_PROBE = """
import json, sys
from texprep.geometry.io import load_mesh
from texprep.metrics.distortion import measure
from texprep.unwrap_job import unwrap
mesh = unwrap(load_mesh(sys.argv[1]), "spherical", tangents=False).mesh
print(json.dumps(measure(mesh)))
"""


def test_the_summary_is_the_same_for_any_blas_thread_count(data_dir):
    """Its weighted sums use no BLAS (whose split over threads moves the last digits), so the
    command line (one BLAS thread, texprep.process) and a library caller agree to the bit."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")}
    got = [subprocess.run([sys.executable, "-c", BLAS_PROBE, str(data_dir / "models" / "igea.ply")], check=True,
                          capture_output=True, text=True, timeout=300, env={**env, "OPENBLAS_NUM_THREADS": n}).stdout
           for n in ("1", "2")]
    assert got[0] == got[1] and '"l2_stretch"' in got[0]
