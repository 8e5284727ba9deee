"""texprep.geometry.normals: face cross products and the one smooth vertex normal."""

from __future__ import annotations

import numpy as np
import pytest

from texprep.geometry import normals
from texprep.geometry.io import load_mesh


@pytest.mark.parametrize("block", [7, 1 << 14])
def test_face_normals_in_blocks_are_the_cross_products(data_dir, monkeypatch, block):
    """face_normals runs in blocks of faces: every block size gives np.cross's bits, float64 and
    float32, on a mesh of more faces than one block holds."""
    monkeypatch.setattr(normals, "NORMAL_BLOCK", block)
    m = load_mesh(data_dir / "models/max-planck.obj")
    assert m.n_faces > 1 << 14
    for dt in (np.float64, np.float32):
        p = m.positions.astype(dt)
        t = p[m.indices]
        want = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        got = normals.face_normals(p, m.indices)
        assert got.dtype == dt and got.tobytes() == np.ascontiguousarray(want.T).tobytes()


def test_smooth_normals_are_the_unit_sums_of_the_face_cross_products(data_dir):
    m = load_mesh(data_dir / "models/suzanne.obj")
    t = m.positions[m.indices]
    cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    acc = np.zeros_like(m.positions)
    for c in range(3):
        np.add.at(acc, m.indices[:, c], cross)
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    some = length[:, 0] > 0  # suzanne has a vertex whose face normals cancel: +z there
    got = normals.smooth_normals(m.positions, m.indices)
    assert got.shape == m.positions.shape and got.flags.c_contiguous and 0 < (~some).sum() < 5
    np.testing.assert_allclose(got[some], acc[some] / length[some], atol=1e-12)
    np.testing.assert_array_equal(got[~some], [[0.0, 0.0, 1.0]] * int((~some).sum()))


def test_smooth_normals_fall_back_to_z_and_ignore_scale():
    pos = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]])  # vertex 3 is in no face
    faces = np.array([[0, 1, 2]])
    n = normals.smooth_normals(pos, faces)
    np.testing.assert_array_equal(n, [[0, 0, 1.0]] * 4)
    flat = normals.smooth_normals(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), faces)  # no area
    np.testing.assert_array_equal(flat, [[0, 0, 1.0]] * 3)
    for scale in (1e-200, 1e200):  # the cross products would underflow / overflow unscaled
        np.testing.assert_allclose(normals.smooth_normals(pos[:3] * scale, faces), n[:3])
    nan = normals.smooth_normals(np.array([[0.0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]), faces)
    np.testing.assert_array_equal(nan, [[0, 0, 1.0]] * 3)
