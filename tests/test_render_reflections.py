"""Screen-space reflections (RenderOptions.reflections): a mirror floor shows the red cube standing
on it; a convex model, which can see nothing of itself, is drawn as without them."""

from __future__ import annotations

import numpy as np
import pytest
from render_scenes import plane, sphere, to_linear
from scipy.ndimage import binary_dilation

from texprep.render.camera import Camera
from texprep.render.env import uniform_environment
from texprep.render.scene import Light, RenderOptions, render
from texprep.types import Asset, MaterialPack, Mesh, TextureMap

DARK = Light(intensity=0.0)


def _floor_and_cube() -> Asset:
    """A white floor (4 x 4, y = 0) and a red cube (side 0.9) on it; all smooth metal."""
    fl = plane(9)
    pos = fl.positions[:, [0, 2, 1]] * [2.0, 1.0, -2.0]  # z = 0 facing +z -> y = 0 facing +y
    floor = Mesh(pos, fl.indices, normals=np.tile([0.0, 1.0, 0.0], (len(pos), 1)),
                 uvs=np.tile([0.1, 0.5], (len(pos), 1)), name="floor")
    corners, faces, normals = [], [], []
    for axis in range(3):  # each face its own 4 vertices (flat normals)
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u, v = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            base = len(corners)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                corners.append((n + a * u + b * v) * 0.45 + [0.0, 0.45, 0.0])
                normals.append(n)
            quad = [(0, 1, 2), (0, 2, 3)] if sign > 0 else [(0, 2, 1), (0, 3, 2)]
            faces += [[base + i for i in f] for f in quad]
    cube_pos = np.array(corners)
    positions = np.vstack([floor.positions, cube_pos])
    indices = np.vstack([floor.indices, np.array(faces) + len(floor.positions)])
    uvs = np.vstack([floor.uvs, np.tile([0.9, 0.5], (len(cube_pos), 1))])
    mesh = Mesh(positions, indices.astype(np.int64), normals=np.vstack([floor.normals, normals]), uvs=uvs,
                name="floor_cube")
    px = np.ones((16, 16, 3), np.float32)
    px[:, 8:, 1:] = 0.0  # u < 0.5 white, else red
    albedo = TextureMap("albedo", None, 16, 16, 3, 8, "linear", pixels=px)
    return Asset(mesh, material=MaterialPack("floor_cube", {"albedo": albedo}, (16, 16)))


def _frame(asset, reflections: bool, tmp_path, supersample: int = 1) -> np.ndarray:
    opts = RenderOptions(size=192, camera=Camera(0.0, 25.0, None, 35.0), light=DARK, tonemap=False,
                         background=False, roughness=0.05, samples=0, reflections=reflections,
                         supersample=supersample)
    return to_linear(render(asset, uniform_environment(), opts, cache_dir=tmp_path).image)


@pytest.mark.parametrize("supersample", [1, 2])  # one mirror ray; GGX-sampled rays (shade.frag LOBE)
def test_the_mirror_floor_reflects_the_cube(tmp_path, supersample):
    asset = _floor_and_cube()
    plain, refl = _frame(asset, False, tmp_path, supersample), _frame(asset, True, tmp_path, supersample)
    red = lambda img: (img[..., 0] > 0.5) & (img[..., 1] < 0.2) & (img[..., 2] < 0.2)  # noqa: E731
    cube = red(plain)  # without reflections only the cube itself is red
    assert cube.sum() > 500
    mirrored = red(refl) & ~cube
    rows_cube, rows_mirror = np.nonzero(cube)[0], np.nonzero(mirrored)[0]
    # the cube's reflection: red floor below the cube in the picture, of a size like the cube's
    assert mirrored.sum() > 0.3 * cube.sum(), (mirrored.sum(), cube.sum())
    assert np.median(rows_mirror) > rows_cube.max() - 2
    # elsewhere (a few pixels away from the reflection's edge) the floor still mirrors the white sky
    floor = (plain.min(axis=2) > 0.5) & ~binary_dilation(mirrored | cube, iterations=3)
    changed = np.abs(refl[floor] - plain[floor]).max(axis=1) > 0.05  # (lobe rays: a few stray ones)
    assert floor.sum() > 2000 and changed.mean() < 0.01, (floor.sum(), changed.sum())


@pytest.mark.parametrize("supersample", [1, 2])
@pytest.mark.parametrize("roughness", [0.05, 0.3, 0.9])
def test_a_convex_model_is_drawn_as_without_reflections(tmp_path, roughness, supersample):
    # every ray leaves the sphere: nothing to reflect but the environment (AO 1: no SO to lift)
    opts = dict(size=128, camera=Camera.view("three-quarter"), light=DARK, tonemap=False, background=False,
                metallic=1.0, roughness=roughness, samples=0, supersample=supersample)
    env = uniform_environment()
    a = render(sphere(4), env, RenderOptions(**opts), cache_dir=tmp_path).image.astype(int)
    b = render(sphere(4), env, RenderOptions(**opts, reflections=True), cache_dir=tmp_path).image.astype(int)
    assert np.abs(a - b).max() <= 1
