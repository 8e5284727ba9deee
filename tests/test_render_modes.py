"""The analysis views: heat maps on a fixed scale, texel density, seams, checker squares."""

from __future__ import annotations

import numpy as np
import pytest
from render_scenes import plane

from texprep.geometry.layout import apply_layout
from texprep.geometry.unwrap import project
from texprep.render.camera import Camera
from texprep.render.heatmap import colors
from texprep.render.scene import RenderOptions, render
from texprep.samples.models import cylinder
from texprep.types import Asset, MaterialPack
from texprep.uv_options import uv_options

FRONT = Camera.view("front")


def _centre(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    return img[h // 2 - 3:h // 2 + 3, w // 2 - 3:w // 2 + 3].reshape(-1, 3).mean(axis=0)


def test_stretch_heat_map_colour_is_the_fixed_scale_colour_of_the_face_value():
    mesh = plane(11, uv=lambda x, y: np.stack([2 * x, y], 1))  # L2 stretch 1.118034 on every face
    img = render(mesh, None, RenderOptions(mode="stretch", size=128, camera=FRONT, samples=0)).image
    lit = 0.35 + 0.65 * 1.0  # the headlight at the centre of a plane facing the camera (n.v ~ 1)
    want = colors(np.array([np.sqrt(1.25)]), "stretch")[0] * lit * 255
    assert np.abs(_centre(img) - want).max() < 6
    # an isometric plane is the scale's low end: another colour
    iso = render(plane(11), None, RenderOptions(mode="stretch", size=128, camera=FRONT, samples=0)).image
    assert np.abs(_centre(iso) - _centre(img)).max() > 20


def test_density_is_neutral_at_one_texel_per_pixel_and_red_above():
    size = 128
    # the plane spans about `span` pixels: scale UVs so that one texel of a 64-texel pack is one pixel
    base = render(plane(3), None, RenderOptions(mode="normals", size=size, camera=FRONT, samples=0)).image
    span = (base.sum(axis=2) != 3 * 128).any(axis=0).sum()
    pack = MaterialPack("p", {}, (64, 64))

    def density(scale: float) -> np.ndarray:
        mesh = plane(3, uv=lambda x, y: np.stack([x, y], 1) * scale)
        return _centre(render(Asset(mesh, pack), None, RenderOptions(mode="density", size=size, camera=FRONT,
                                                                      samples=0)).image)
    one = density(span / 2 / 64)  # uv spans span/64 tiles over span pixels: 1 texel per pixel
    assert np.abs(one - one.mean()).max() < 12 and one.mean() > 200  # near white
    hi = density(span / 2 / 64 * 8)  # 8 texels per pixel
    assert hi[0] > hi[2] + 80  # red
    lo = density(span / 2 / 64 / 8)
    assert lo[2] > lo[0] + 80  # blue


def test_seams_view_draws_red_lines_only_where_there_are_seams():
    def red_pixels(mesh) -> int:
        img = render(mesh, None, RenderOptions(mode="seams", size=160, camera=Camera(170.0, 10.0), samples=0)).image
        px = img.reshape(-1, 3).astype(int)
        return int(((px[:, 0] > 200) & (px[:, 1] < 60) & (px[:, 2] < 60)).sum())

    cyl = cylinder()
    cyl = apply_layout(cyl, project(cyl, uv_options("cylindrical")))
    assert red_pixels(cyl) > 40  # the cylindrical seam runs down the back
    assert red_pixels(plane(11)) == 0


@pytest.mark.parametrize("aspect", [1.0, 2.0])
def test_checker_cells_follow_the_uvs(aspect):
    # u = x, v = aspect * y: squares of 1/4 tile are aspect times shorter in y on screen
    mesh = plane(11, uv=lambda x, y: np.stack([x, aspect * y], 1))
    img = render(mesh, None, RenderOptions(mode="checker", size=256, camera=FRONT, samples=0)).image
    g = img[..., 0].astype(int)
    row, col = g[128, 60:196], g[60:196, 128]
    flips_x = int((np.abs(np.diff(row)) > 60).sum())
    flips_y = int((np.abs(np.diff(col)) > 60).sum())
    assert flips_x >= 3 and flips_y == pytest.approx(aspect * flips_x, abs=1.5)
