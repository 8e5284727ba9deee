"""Geometry AO baked on the GL context: darker in a known concavity than on convex parts, and a
white furnace render of the result is uniform once the baked AO is divided out."""

from __future__ import annotations

import numpy as np
import pytest
from transfer_scenes import Scene, baked_image

from texprep.geometry.layout import apply_layout
from texprep.geometry.unwrap import project
from texprep.samples.models import capsule, torus
from texprep.transfer import TransferOptions, ao
from texprep.transfer.job import transfer_file
from texprep.uv_options import uv_options


def at_faces(mesh, texels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(texel at each face's centroid uv, centroid, mean normal): centroids lie inside charts."""
    h, w = texels.shape
    uv = mesh.uvs[mesh.indices].mean(1)
    col = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    row = np.clip(((1 - uv[:, 1]) * h).astype(int), 0, h - 1)
    return texels[row, col], mesh.positions[mesh.indices].mean(1), mesh.normals[mesh.indices].mean(1)


@pytest.fixture(scope="module")
def torus_atlas():
    m = torus()
    return apply_layout(m, project(m, uv_options("atlas", uv_space="atlas")))


def test_ao_darker_inside_the_torus_hole_than_outside(torus_atlas):
    m = torus_atlas
    occ, stats = ao.bake(m, m.uvs, 256, rays=16)
    v, p, n = at_faces(m, occ)
    radial = p[:, [0, 2]] / np.linalg.norm(p[:, [0, 2]], axis=1, keepdims=True)
    facing_out = np.einsum("ij,ij->i", n[:, [0, 2]] / np.linalg.norm(n, axis=1, keepdims=True), radial)
    inner, outer = v[facing_out < -0.9], v[facing_out > 0.9]
    # the inner equator sees the ring across the hole: about a quarter of its hemisphere
    assert inner.mean() < 0.85 and outer.mean() > 0.97
    assert inner.max() < outer.min()
    assert stats["directions"] == 32 and 0 < stats["p5"] < stats["mean"] < 1


def test_ao_of_a_convex_shape_is_one():
    m = capsule()
    m = apply_layout(m, project(m, uv_options("atlas", uv_space="atlas")))
    occ, _ = ao.bake(m, m.uvs, 128, rays=16)
    assert at_faces(m, occ)[0].min() > 0.95  # nothing to hide behind on a convex surface


def test_ao_distance_ignores_far_occluders(torus_atlas):
    m = torus_atlas
    near, _ = ao.bake(m, m.uvs, 128, rays=16, distance=0.2)  # the ring across the hole is 1.3 away
    far, _ = ao.bake(m, m.uvs, 128, rays=16)
    assert at_faces(m, near)[0].mean() > at_faces(m, far)[0].mean() + 0.02


def furnace(glb, work):
    """Linear radiance of the object's pixels in a white furnace (diffuse only, no sun) and the
    baked occlusion seen at the same pixels."""
    from texprep.geometry.io import load_mesh
    from texprep.render.camera import Camera
    from texprep.render.env import uniform_environment
    from texprep.render.job import load_asset
    from texprep.render.scene import Light, RenderOptions, render
    from texprep.transfer.measure import screen_texels

    cam = Camera.view("three-quarter")
    asset = load_asset(glb, work)
    img = render(asset, uniform_environment(), RenderOptions(size=160, camera=cam, light=Light(intensity=0.0),
                                                             tonemap=False, specular=0.0, samples=0)).image
    c = img[..., 0].astype(float) / 255
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    occ = baked_image(glb, "occlusionTexture")[..., 0].astype(np.float32) / 255
    seen, covered = screen_texels(load_mesh(glb), occ, cam, 160)
    from scipy.ndimage import binary_erosion

    inside = binary_erosion(covered, iterations=2)  # no silhouette pixels (blended with the sky)
    return lin[inside], seen[inside]


def test_baked_ao_and_the_files_own_occlusion_take_the_darker(tmp_path, own=0.8):
    # both estimate the same occlusion: min(own, geometry), not own x geometry (counted twice)
    m = torus(sections=32, rings=16)
    opts = TransferOptions(size=128, padding=4, measure=False, bake_ao=True, ao_rays=16)
    baked = []
    for occlusion in (None, own):
        s = Scene()
        mat = {"pbrMetallicRoughness": {"metallicFactor": 0.0}}
        if occlusion is not None:
            mat["occlusionTexture"] = {"index": s.texture(np.full((4, 4, 3), round(own * 255), np.uint8))}
        s.primitive(m.positions, m.indices, np.zeros((len(m.positions), 2)), s.material(mat), m.normals)
        out = tmp_path / f"torus_{occlusion}.glb"
        transfer_file(s.write(tmp_path / f"src_{occlusion}.glb"), out, opts)
        baked.append(baked_image(out, "occlusionTexture")[..., 0].astype(float) / 255)
    geometry, both = baked
    assert (geometry < own - 0.05).any() and (geometry > own + 0.05).any()  # each wins somewhere
    assert np.abs(both - np.minimum(geometry, round(own * 255) / 255)).max() <= 1.5 / 255


@pytest.mark.slow
def test_white_furnace_is_uniform_apart_from_the_baked_ao(tmp_path):
    m = torus(sections=48, rings=24)
    s = Scene()
    mat = s.material({"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0,
                                               "roughnessFactor": 1.0}})
    s.primitive(m.positions, m.indices, None, mat, m.normals)
    src = s.write(tmp_path / "torus.glb")
    opts = TransferOptions(size=256, padding=4, measure=False, bake_ao=True, ao_rays=16)
    out = tmp_path / "torus_ao.glb"
    summary = transfer_file(src, out, opts)
    assert summary["ao"]["mean"] < 0.97
    radiance, occ = furnace(out, tmp_path / "w1")
    assert radiance.std() / radiance.mean() > 0.05  # the hole is visibly darker ...
    ratio = radiance[occ > 0.3] / occ[occ > 0.3]
    assert abs(np.median(ratio) - 1.0) < 0.05 and ratio.std() < 0.05  # ... by exactly the baked AO
