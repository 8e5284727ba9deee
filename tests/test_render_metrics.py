"""Screen-space distortion equals the mesh metrics on analytic maps and on visible faces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from render_scenes import plane

from texprep.geometry.layout import apply_layout
from texprep.geometry.unwrap import project
from texprep.metrics.distortion import face_distortion, measure
from texprep.render import screen_metrics
from texprep.render.camera import Camera
from texprep.samples.models import torus
from texprep.uv_options import uv_options


@pytest.mark.parametrize("camera", [Camera.view("front"), Camera(30.0, 20.0), Camera(-50.0, -35.0, fov=60.0)])
def test_planar_u_equals_2x_gives_l2_1_118034_and_k_2(camera):
    mesh = plane(11, uv=lambda x, y: np.stack([2 * x, y], 1))
    s = screen_metrics.sample(mesh, camera, 256)
    got = screen_metrics.summarize(s, resolution=1024)
    want = measure(mesh)
    assert want["l2_stretch"] == pytest.approx(math.sqrt(1.25), abs=1e-9)
    assert got["l2_stretch"] == pytest.approx(1.118034, abs=1e-4)
    assert got["angle"]["mean"] == pytest.approx(2.0, abs=1e-4)
    assert got["linf_stretch"] == pytest.approx(math.sqrt(2), abs=1e-3)
    assert got["pixels"] > 5000
    # texels per pixel: sqrt(UV area per pixel) x resolution, positive and finite
    assert 0 < got["texels_per_pixel"]["p5"] <= got["texels_per_pixel"]["p95"] < 1e4


def test_an_isometric_map_is_l2_1_k_1():
    mesh = plane(11)  # uv = (x, y)
    got = screen_metrics.summarize(screen_metrics.sample(mesh, Camera(20.0, 10.0), 128))
    assert got["l2_stretch"] == pytest.approx(1.0, abs=1e-4)
    assert got["angle"]["max"] == pytest.approx(1.0, abs=1e-3)


def test_per_face_screen_values_match_the_mesh_metrics_on_visible_faces():
    t = torus()
    t = apply_layout(t, project(t, uv_options("cylindrical")))
    s = screen_metrics.sample(t, Camera.view("three-quarter"), 384)
    pf = screen_metrics.per_face(s, t.n_faces)
    fd = face_distortion(t.positions, t.indices, t.uvs)
    seen = pf["pixels"] >= 20
    assert seen.sum() > 300  # many faces measured, and not all faces (the back is hidden)
    assert seen.sum() < t.n_faces
    for key, mesh_value in (("K", fd.K), ("sigma1", fd.sigma1), ("sigma2", fd.sigma2)):
        err = np.abs(pf[key][seen] / mesh_value[seen] - 1)
        assert np.median(err) < 1e-3 and np.percentile(err, 95) < 1e-2, key
    # the view's K differs from a plane's: the cylindrical torus is not conformal
    assert screen_metrics.summarize(s)["angle"]["mean"] > 1.2
