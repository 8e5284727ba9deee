"""GPU objects kept between frames (texprep.render.resources) and the lean G-buffer's precision.

Keeping buffers, textures and targets must never show a stale picture: a frame drawn from the
cache equals one drawn after everything was released, a new mesh is drawn as itself, and an
entry goes when its owner dies or the byte budget is exceeded.
"""

from __future__ import annotations

import gc

import numpy as np
import pytest
from render_scenes import sphere, to_linear

from texprep.render import resources
from texprep.render.camera import Camera
from texprep.render.env import sky_environment, uniform_environment
from texprep.render.scene import Light, RenderOptions, mesh_buffers, render

OPTS = RenderOptions(size=96, camera=Camera.view("three-quarter"))


@pytest.fixture(scope="module")
def env():
    return sky_environment(128)


def test_a_cached_frame_equals_a_fresh_one(env, tmp_path):
    mesh = sphere(3)
    first = render(mesh, env, OPTS, cache_dir=tmp_path).image
    again = render(mesh, env, OPTS, cache_dir=tmp_path).image  # buffers, targets, textures reused
    resources.clear()
    fresh = render(mesh, env, OPTS, cache_dir=tmp_path).image
    assert np.array_equal(first, again) and np.array_equal(again, fresh)
    for mode in ("checker", "normals"):
        opts = RenderOptions(mode=mode, size=96)
        uv = mesh.replace(uvs=mesh.positions[:, :2] * 0.5 + 0.5)
        a = render(uv, env, opts).image
        resources.clear()
        assert np.array_equal(a, render(uv, env, opts).image)


def test_a_new_mesh_is_drawn_as_itself_not_from_the_cache(env, tmp_path):
    big = sphere(3)
    small = big.replace(positions=big.positions * np.array([1.0, 0.4, 1.0]))  # shares the index array
    a = render(big, env, OPTS, cache_dir=tmp_path).image
    b = render(small, env, OPTS, cache_dir=tmp_path).image
    resources.clear()
    assert np.array_equal(b, render(small, env, OPTS, cache_dir=tmp_path).image)
    assert (np.abs(a.astype(int) - b).max(axis=2) > 30).mean() > 0.05  # a squashed sphere: another outline


def test_entries_go_with_their_owner_and_past_the_budget(monkeypatch):
    resources.clear()
    mesh = sphere(2)
    prep, vbo, _ = mesh_buffers(mesh)
    assert mesh_buffers(mesh)[1] is vbo  # the same GPU buffer, not a new upload
    del mesh, prep
    gc.collect()
    resources.purge()
    assert not any(k[0] == "mesh" for k in resources._entries)  # released with its mesh
    keep = [sphere(2), sphere(2)]
    monkeypatch.setattr(resources, "BUDGET", 1)  # smaller than any entry: only the newest stays
    mesh_buffers(keep[0])
    mesh_buffers(keep[1])
    assert [k for k in resources._entries if k[0] == "mesh"] == [("mesh", id(keep[1]))]
    resources.trim()  # after a frame: not even the newest outlives an exceeded budget
    assert not resources._entries and resources._total == 0


def test_dark_albedo_keeps_its_level_in_the_8_bit_g_buffer(tmp_path):
    # sRGB8 storage: linear albedo 0.004 would be 1 of 255 in a linear 8-bit target (0.0039,
    # shown as 13 of 255) and 0.002 would be 1 too; sRGB keeps them apart at their true levels
    opts = RenderOptions(size=96, light=Light(intensity=0.0), tonemap=False, background=False, metallic=0.0,
                         specular=0.0, samples=4)
    levels = []
    for a in (0.002, 0.004):
        img = render(sphere(3), uniform_environment(), RenderOptions(**{**opts.__dict__, "base_color": (a, a, a, 1.0)}),
                     cache_dir=tmp_path).image
        centre = img[40:56, 40:56].reshape(-1, 3)
        levels.append(to_linear(centre).mean())
    for want, got in zip((0.002, 0.004), levels, strict=True):
        assert abs(got - want) < 0.25 * want  # the furnace: radiance = albedo x 1


def test_a_frame_never_loses_its_own_buffers_past_the_budget(env, tmp_path, monkeypatch):
    # issue 22 B9: past the budget, the lookups of one frame released that frame's index buffer
    mesh = sphere(3)
    want = {m: render(mesh, env, RenderOptions(mode=m, size=64), cache_dir=tmp_path).image for m in ("pbr", "normals")}
    resources.clear()
    monkeypatch.setattr(resources, "BUDGET", 1)  # every entry is past it
    for mode, image in want.items():
        assert np.array_equal(render(mesh, env, RenderOptions(mode=mode, size=64), cache_dir=tmp_path).image, image)
    assert not resources._entries and not resources._pinned  # the budget holds again after the frame


@pytest.mark.slow
@pytest.mark.parametrize("size", [4096, 8192])
def test_a_frame_larger_than_the_budget_renders(env, tmp_path, size):
    mesh = sphere(3)
    image = render(mesh, env, RenderOptions(size=size, samples=0), cache_dir=tmp_path).image
    assert image.shape == (size, size, 3)
    centre = image[size // 2 - 4:size // 2 + 4, size // 2 - 4:size // 2 + 4]
    assert centre.std() < 40 and image.std() > 5  # the sphere is drawn, not a blank target
    assert resources._total <= resources.BUDGET  # the frame's targets did not outlive it
