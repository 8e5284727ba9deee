"""Physical checks of the PBR renderer: furnace, mirror reflection, tangent handedness."""

from __future__ import annotations

import numpy as np
import pytest
from render_scenes import blob_environment, plane, sphere, to_linear

from texprep.geometry.tangents import compute_tangents
from texprep.render.camera import Camera
from texprep.render.env import Environment, uniform_environment
from texprep.render.scene import Light, RenderOptions, render
from texprep.types import Asset, MaterialPack, TextureMap

DARK = Light(intensity=0.0)


def _interior(mask: np.ndarray, steps: int = 3) -> np.ndarray:
    m = mask.copy()
    for _ in range(steps):  # erode: the silhouette's multisampled edge is half background
        m[1:-1, 1:-1] &= m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
        m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = False
    return m


def test_furnace_white_lambertian_sphere_is_uniform(tmp_path):
    opts = RenderOptions(size=256, camera=Camera.view("three-quarter"), light=DARK, exposure=0.5, tonemap=False,
                         background=False, metallic=0.0, specular=0.0, samples=0)
    img = render(sphere(4), uniform_environment(), opts, cache_dir=tmp_path).image
    mask = _interior(img.sum(axis=2) > 0)
    assert mask.sum() > 0.3 * 256 * 256  # the sphere fills a good part of the frame
    lin = to_linear(img[mask])
    # radiance = albedo * L = 1, times the exposure 0.5; 8-bit steps are 0.4 % at this level
    assert abs(lin.mean() - 0.5) < 0.01
    assert (np.abs(lin - lin.mean()) / lin.mean()).max() < 0.02


@pytest.mark.parametrize("roughness", [0.5, 1.0])
def test_furnace_white_rough_metal_sphere_loses_no_energy(tmp_path, roughness):
    # single-scattering GGX alone reflects A + B < 1 of a rough lobe's light (a grey, darker rim);
    # the multiple-scattering term gives back the rest: a white metal reflects the furnace whole
    opts = RenderOptions(size=256, camera=Camera.view("three-quarter"), light=DARK, exposure=0.5, tonemap=False,
                         background=False, metallic=1.0, roughness=roughness, samples=0)
    img = render(sphere(4), uniform_environment(), opts, cache_dir=tmp_path).image
    lin = to_linear(img[_interior(img.sum(axis=2) > 0)])
    assert abs(lin.mean() - 0.5) < 0.01
    assert (np.abs(lin - lin.mean()) / lin.mean()).max() < 0.03


def test_furnace_fails_with_a_directional_light(tmp_path):
    # the same check sees the shading a light adds: it can fail
    opts = RenderOptions(size=128, light=Light(intensity=1.0), exposure=0.5, tonemap=False, background=False,
                         metallic=0.0, specular=0.0, samples=0)
    img = render(sphere(4), uniform_environment(), opts, cache_dir=tmp_path).image
    lin = to_linear(img[_interior(img.sum(axis=2) > 0)])
    assert (np.abs(lin - lin.mean()) / lin.mean()).max() > 0.1


def _mirror_point(d0: np.ndarray, cam: Camera) -> np.ndarray:
    """The sphere point whose mirror reflection towards the eye comes from direction d0."""
    eye = cam.eye()
    best, p = -2.0, None
    g = np.random.default_rng(0).normal(size=(400000, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    v = eye - g
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    visible = (g * v).sum(1) > 0
    r = 2 * (g * v).sum(1, keepdims=True) * g - v
    score = np.where(visible, r @ d0, -2)
    i = int(np.argmax(score))
    best, p = score[i], g[i]
    assert best > 0.999
    return p


def _pixel(p: np.ndarray, cam: Camera, size: int) -> np.ndarray:
    view, proj = cam.matrices()
    c = proj @ view @ np.append(p, 1.0)
    ndc = c[:2] / c[3]
    return np.array([(1 - ndc[1]) / 2 * size, (ndc[0] + 1) / 2 * size])  # (row, col)


@pytest.mark.slow
def test_mirror_sphere_reflects_the_brightest_direction_where_geometry_says(tmp_path):
    size = 256
    for d0, view in (((0.5, 0.45, 0.74), "front"), ((-0.7, 0.2, 0.3), "three-quarter")):
        d0 = np.asarray(d0) / np.linalg.norm(d0)
        cam = Camera.view(view)
        opts = RenderOptions(size=size, camera=cam, light=DARK, background=False, metallic=1.0, roughness=0.0,
                             exposure=0.05, samples=0)
        img = render(sphere(5), blob_environment(d0), opts, cache_dir=tmp_path).image
        lum = img.astype(float).sum(axis=2)
        seen = np.array(np.unravel_index(np.argmax(lum), lum.shape), float)
        want = _pixel(_mirror_point(d0, cam), cam, size)
        assert np.linalg.norm(seen - want) < 3.0, (view, seen, want)


def _normal_pack(slope: float) -> MaterialPack:
    m = np.array([slope, slope, 1.0])
    m /= np.linalg.norm(m)
    px = np.broadcast_to(np.round((m * 0.5 + 0.5) * 255).astype(np.uint8), (4, 4, 3)).copy()
    tm = TextureMap("normal", None, 4, 4, 3, 8, "linear", pixels=px)
    return MaterialPack("slope", {"normal": tm}, (4, 4))


def test_normal_map_on_mirrored_uvs_shades_the_same_on_both_halves(tmp_path):
    # u = |x| mirrors the texture at x = 0; a slope towards +u and +v must light both halves alike
    mesh = compute_tangents(plane(21, uv=lambda x, y: np.stack([np.abs(x), y], 1)))
    assert (mesh.tangents[:, 3] < 0).any() and (mesh.tangents[:, 3] > 0).any()
    env = Environment(np.zeros((16, 32, 3), np.float32), "black")
    light = Light(direction=(0.0, -1.0, -1.0), intensity=3.0)  # from above, symmetric in x
    opts = RenderOptions(size=128, camera=Camera.view("front"), light=light, background=False, metallic=0.0,
                         specular=0.0, tonemap=False, exposure=0.5, samples=0)
    bumped = render(Asset(mesh, _normal_pack(0.6)), env, opts, cache_dir=tmp_path).image.astype(float)
    flat = render(Asset(mesh), env, opts, cache_dir=tmp_path).image.astype(float)
    mask = _interior(flat.sum(axis=2) > 0)
    cols = np.where(mask.any(axis=0))[0]
    mid = (cols[0] + cols[-1] + 1) / 2
    left = bumped[:, cols[0]:int(mid) - 2][mask[:, cols[0]:int(mid) - 2]].mean()
    right = bumped[:, int(mid) + 2:cols[-1] + 1][mask[:, int(mid) + 2:cols[-1] + 1]].mean()
    # the v slope tilts both halves towards the light: brighter than flat, and equally so
    assert left > flat[mask].mean() * 1.05 and right > flat[mask].mean() * 1.05
    assert abs(left - right) / right < 0.01
    assert np.abs(bumped[:, ::-1] - bumped)[mask & mask[:, ::-1]].mean() < 2.0  # a mirror image
