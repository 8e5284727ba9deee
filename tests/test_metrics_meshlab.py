"""Cross-check against pymeshlab's per-face texture distortion (filter_colorproc, vcglib).

pymeshlab (read off 2025.7.post1; test_area_distortion_is_the_documented_formula and the
right-triangle closed form probe the behaviour): compute_scalar_by_aspect_ratio_per_face(metric=...) with
- "Texture Area Distortion": Q = |alpha * S - A| / A, S = sum A / sum alpha (signed sums),
  which is ours exactly: Q = |sign(alpha) e^l c - 1| with c = sum|alpha| / sum alpha;
- "Texture Angle Distortion": Q = mean over the 3 corners of |angle_3D - angle_UV| / angle_3D.
  Not a function of K alone, but 0 iff K = 1, and each corner moves by at most
  2 asin((K - 1) / (K + 1)), so Q <= (2/3) asin((K - 1) / (K + 1)) sum 1 / angle_3D.
See docs/metrics.md for the derivation of the bound.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymeshlab
import pytest
from scipy.stats import spearmanr
from test_metrics import grid, read_obj

from texprep.metrics.distortion import face_distortion


def meshlab_quality(pos, idx, uv, metric: str) -> np.ndarray:
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(pos, np.asarray(idx, dtype=np.int32), v_tex_coords_matrix=uv))
    ms.compute_scalar_by_aspect_ratio_per_face(metric=metric)
    return ms.current_mesh().face_scalar_array()


def corner_angles(pos, idx) -> np.ndarray:
    """(F, 3) interior angles of the 3D triangles."""
    p = pos[idx]
    out = np.empty(idx.shape)
    for e in range(3):
        a, b = p[:, (e + 1) % 3] - p[:, e], p[:, (e + 2) % 3] - p[:, e]
        cos = np.einsum("ij,ij->i", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        out[:, e] = np.arccos(np.clip(cos, -1, 1))
    return out


def spot(data_dir: Path):
    m = read_obj(data_dir / "models" / "spot" / "spot_triangulated.obj")
    return m.positions, m.indices, m.uvs


def test_area_distortion_is_the_documented_formula():
    # the behaviour the mapping above relies on, probed instead of pinning pymeshlab's version:
    # three unit right triangles (A = 1/2) with uv areas alpha = 1/2, -1/2 (mirrored), 2, so the
    # signed S = sum A / sum alpha = 3/4 and Q = |alpha S - A| / A = 1/4, 7/4, 2
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    pos = np.concatenate([tri + [3.0 * k, 0, 0] for k in range(3)])
    uv = np.concatenate([tri[:, :2], tri[:, :2] * [-1, 1], tri[:, :2] * 2])
    q = meshlab_quality(pos, np.arange(9).reshape(3, 3), uv, "Texture Area Distortion")
    np.testing.assert_allclose(q, [0.25, 1.75, 2.0], rtol=1e-6)


def test_area_distortion_matches_exactly(data_dir):
    pos, idx, uv = spot(data_dir)
    q = meshlab_quality(pos, idx, uv, "Texture Area Distortion")
    fd = face_distortion(pos, idx, uv)
    assert not fd.degenerate.any()
    c = np.abs(fd.area_uv).sum() / fd.area_uv.sum()
    ours = np.abs(np.sign(fd.area_uv) * np.exp(fd.log_area) * c - 1)
    diff = np.abs(ours - q)
    # MeshLab sums in single precision (~1e-6 relative); tiny UV triangles lose more digits
    assert np.median(diff) < 1e-5 and np.quantile(diff, 0.999) < 1e-4 and diff.max() < 1e-3
    assert fd.flipped.sum() == 1 and q[fd.flipped][0] > 1  # a folded face: signed area


def test_angle_distortion_zero_bound_and_rank(data_dir):
    pos, idx, uv = spot(data_dir)
    q = meshlab_quality(pos, idx, uv, "Texture Angle Distortion")
    fd = face_distortion(pos, idx, uv)
    delta = np.arcsin((fd.K - 1) / (fd.K + 1))
    bound = 2 / 3 * delta * (1 / corner_angles(pos, idx)).sum(axis=1)
    assert (q <= bound * (1 + 1e-4) + 1e-6).all()
    assert spearmanr(q, fd.K).statistic > 0.95
    # a conformal map (a rotation and scale of the 3D layout) has Q = 0 and K = 1
    m = np.array([[0.6, -0.8], [0.8, 0.6]]) * 3.0
    gp, gi = grid(3)
    conformal = gp[:, :2] @ m.T
    assert np.abs(meshlab_quality(gp, gi, conformal, "Texture Angle Distortion")).max() < 1e-5
    assert np.allclose(face_distortion(gp, gi, conformal).K, 1.0)


def test_angle_distortion_closed_form_right_triangle():
    # (0,0), (1,0), (0,1) under u = 2x: angles 90/45/45 become 90/atan(1/2)/atan(2), so two
    # corners move by atan(1/3) each, relative to 45 degrees
    pos = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    uv = np.c_[2 * pos[:, 0], pos[:, 1]]
    q = meshlab_quality(pos, [[0, 1, 2]], uv, "Texture Angle Distortion")[0]
    assert q == pytest.approx(2 * math.atan(1 / 3) / (math.pi / 4) / 3, rel=1e-6)
    k = face_distortion(pos, [[0, 1, 2]], uv).K[0]
    assert k == pytest.approx(2.0) and math.atan(1 / 3) <= 2 * math.asin((k - 1) / (k + 1))
