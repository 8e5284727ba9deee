"""Supersampling (RenderOptions.supersample): k x k shaded samples a pixel, resolved in linear light."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from render_scenes import plane, sphere

from texprep.errors import InputError
from texprep.render.camera import Camera
from texprep.render.env import uniform_environment
from texprep.render.scene import MAX_SIZE, Light, RenderOptions, downsample, render


def _checker(k: int, tmp_path, samples: int = 0) -> np.ndarray:
    opts = RenderOptions(mode="checker", size=64, camera=Camera(20.0, 35.0, None, 35.0), checker_cells=24.0,
                         samples=samples, supersample=k)
    return render(plane(11), None, opts, cache_dir=tmp_path).image.astype(float)


def test_a_supersampled_frame_is_the_big_frame_resolved(tmp_path):
    opts = RenderOptions(size=48, camera=Camera.view("front"), light=Light(intensity=0.0), samples=0)
    big = render(sphere(3), uniform_environment(), replace(opts, size=96), cache_dir=tmp_path).image
    small = render(sphere(3), uniform_environment(), replace(opts, supersample=2), cache_dir=tmp_path).image
    assert small.shape == (48, 48, 3)
    assert np.array_equal(small, downsample(big, 2))


def test_more_samples_come_nearer_the_converged_picture(tmp_path):
    # a fine checker at a grazing angle aliases at one sample a pixel; k x k samples converge
    ref = _checker(4, tmp_path)
    err = [np.abs(_checker(k, tmp_path) - ref).mean() for k in (1, 2)]
    assert err[1] < 0.6 * err[0], err
    assert err[0] > 2.0  # the aliasing is there to remove (of 255)


def test_downsample_averages_in_linear_light():
    img = np.zeros((2, 2, 3), np.uint8)
    img[0, 0] = img[1, 1] = 255  # half white, half black: linear 0.5 is sRGB 188
    assert downsample(img, 2)[0, 0].tolist() == [188, 188, 188]


def test_a_heat_map_keeps_its_colour_bar_at_the_frame_size(tmp_path):
    m = plane(11)
    opts = RenderOptions(mode="stretch", size=96, camera=Camera.view("front"), samples=0)
    a = render(m, None, opts, cache_dir=tmp_path).image
    b = render(m, None, replace(opts, supersample=2), cache_dir=tmp_path).image
    assert a.shape == b.shape == (96, 96, 3)
    assert np.array_equal(a[:, -12:], b[:, -12:])  # the bar and its labels are drawn once, after


@pytest.mark.parametrize("k", [0, 5, True, 2.0])
def test_supersample_outside_1_to_4_is_refused(k):
    with pytest.raises(InputError, match="supersample"):
        RenderOptions(supersample=k)


def test_supersample_cannot_exceed_the_largest_frame():
    with pytest.raises(InputError, match="size x supersample"):
        RenderOptions(size=MAX_SIZE // 2 + 1, supersample=2)
