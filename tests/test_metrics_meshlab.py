"""Cross-check against pymeshlab's per-face texture distortion (filter_colorproc, vcglib).

pymeshlab 2025.7.post1: compute_scalar_by_aspect_ratio_per_face(metric=...) with
- "Texture Area Distortion": Q = |alpha * S - A| / A, S = sum A / sum alpha (signed sums),
  which is ours exactly: Q = |sign(alpha) e^l c - 1| with c = sum|alpha| / sum alpha;
- "Texture Angle Distortion": Q = sum over corners |angle_3D - angle_UV| (radians). Not a
  function of K alone, but 0 iff K = 1 and bounded by 4 asin((K - 1) / (K + 1)).
See docs/metrics.md for the derivation of the bound.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import spearmanr

from texprep.metrics.distortion import face_distortion

pymeshlab = pytest.importorskip("pymeshlab")

PINNED = "2025.7.post1"


def meshlab_quality(pos, idx, uv, metric: str) -> np.ndarray:
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(pos, np.asarray(idx, dtype=np.int32), v_tex_coords_matrix=uv))
    ms.compute_scalar_by_aspect_ratio_per_face(metric=metric)
    return ms.current_mesh().face_scalar_array()


def spot(data_dir: Path):
    from tests.test_metrics import read_obj

    m = read_obj(data_dir / "models" / "spot" / "spot_triangulated.obj")
    return m.positions, m.indices, m.uvs


def test_pinned_version():
    from importlib.metadata import version

    # the mapping below was read off this version's source; re-check it when this changes
    assert version("pymeshlab") == PINNED


def test_area_distortion_matches_exactly(data_dir):
    pos, idx, uv = spot(data_dir)
    q = meshlab_quality(pos, idx, uv, "Texture Area Distortion")
    fd = face_distortion(pos, idx, uv)
    assert not fd.degenerate.any()
    c = np.abs(fd.area_uv).sum() / fd.area_uv.sum()
    ours = np.abs(np.sign(fd.area_uv) * np.exp(fd.log_area) * c - 1)
    diff = np.abs(ours - q)
    # MeshLab computes in single precision: tiny UV triangles lose digits, the bulk does not
    assert np.median(diff) < 1e-6 and np.quantile(diff, 0.999) < 1e-4 and diff.max() < 1e-3
    assert fd.flipped.sum() == 1 and q[fd.flipped][0] > 1  # a folded face: signed area


def test_angle_distortion_zero_bound_and_rank(data_dir):
    pos, idx, uv = spot(data_dir)
    q = meshlab_quality(pos, idx, uv, "Texture Angle Distortion")
    fd = face_distortion(pos, idx, uv)
    bound = 4 * np.arcsin((fd.K - 1) / (fd.K + 1))
    assert (q <= bound + 1e-4).all()
    assert spearmanr(q, fd.K).statistic > 0.95
    # a conformal map (a rotation and scale of the 3D layout) has Q = 0 and K = 1
    m = np.array([[0.6, -0.8], [0.8, 0.6]]) * 3.0
    from tests.test_metrics import grid

    gp, gi = grid(3)
    conformal = gp[:, :2] @ m.T
    assert np.abs(meshlab_quality(gp, gi, conformal, "Texture Angle Distortion")).max() < 1e-5
    assert np.allclose(face_distortion(gp, gi, conformal).K, 1.0)


def test_angle_distortion_closed_form_right_triangle():
    # (0,0), (1,0), (0,1) under u = 2x: angles 90/45/45 become 90/atan(1/2)/atan(2)
    pos = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    uv = np.c_[2 * pos[:, 0], pos[:, 1]]
    q = meshlab_quality(pos, [[0, 1, 2]], uv, "Texture Angle Distortion")[0]
    assert q == pytest.approx(2 * math.atan(1 / 3), rel=1e-6)
    k = face_distortion(pos, [[0, 1, 2]], uv).K[0]
    assert k == pytest.approx(2.0) and q < 4 * math.asin((k - 1) / (k + 1))
