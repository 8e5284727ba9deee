"""Stage bake.ao through `texprep bake --bake-ao` and `texprep unwrap --pack --bake-ao`: a geometry
AO on TEXCOORD_1 (occlusionTexture.texCoord = 1), darker in a known cavity, validator-clean, and
honoured by texprep's renderer (a white furnace is uniform once the baked AO is divided out)."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from gltf_validator import problems, validate_many
from transfer_scenes import baked_image

from texprep import registry
from texprep.errors import InputError
from texprep.gltf.read import read_document
from texprep.samples.models import torus


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "texprep", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


@pytest.fixture(scope="module")
def torus_obj(tmp_path_factory) -> Path:
    """A closed torus (ring radius 1, tube 0.35 in texprep.samples): its hole is the known cavity."""
    m = torus()
    path = tmp_path_factory.mktemp("ao") / "torus.obj"
    with open(path, "w") as f:
        f.writelines(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in m.positions)
        f.writelines(f"f {a} {b} {c}\n" for a, b, c in m.indices + 1)
    return path


def _mesh_with_uv1(glb: Path):
    from texprep.geometry.io import load_mesh
    from texprep.render.materials import with_uv1

    mesh = with_uv1(load_mesh(glb), glb)
    assert mesh.uvs1 is not None
    return mesh


def _inner_outer(glb: Path) -> tuple[np.ndarray, np.ndarray]:
    """Baked AO at the centroids of faces on the inner equator (facing the hole) and the outer one."""
    mesh = _mesh_with_uv1(glb)
    occ = baked_image(glb, "occlusionTexture").astype(np.float32) / 255
    occ = occ if occ.ndim == 2 else occ[..., 0]
    h, w = occ.shape
    uv = mesh.uvs1[mesh.indices].mean(1)
    v = occ[np.clip(((1 - uv[:, 1]) * h).astype(int), 0, h - 1), np.clip((uv[:, 0] * w).astype(int), 0, w - 1)]
    p = mesh.positions[mesh.indices].mean(1)
    n = np.cross(*(mesh.positions[mesh.indices[:, k]] - mesh.positions[mesh.indices[:, 0]] for k in (1, 2)))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    radial = p[:, [0, 2]] / np.linalg.norm(p[:, [0, 2]], axis=1, keepdims=True)
    facing = np.einsum("ij,ij->i", n[:, [0, 2]], radial)
    return v[facing < -0.9], v[facing > 0.9]


def _occlusion_info(glb: Path) -> tuple[dict, dict]:
    doc, _ = read_document(glb)
    return doc["materials"][0].get("occlusionTexture", {}), doc["meshes"][0]["primitives"][0]["attributes"]


@pytest.mark.slow
def test_bake_and_unwrap_bake_ao_darken_the_cavity_on_texcoord_1(torus_obj, data_dir, tmp_path):
    pack = data_dir / "textures" / "metal_plate"
    baked, unwrapped, plain = tmp_path / "baked.glb", tmp_path / "unwrapped.glb", tmp_path / "plain.glb"
    runs = [("bake", torus_obj, "--pack", pack, "--subdivide", "1", "--bake-ao", "--ao-rays", "16", "-o", baked),
            ("unwrap", torus_obj, "--method", "box", "--pack", pack, "--bake-ao", "--ao-rays", "16", "-o", unwrapped),
            ("unwrap", torus_obj, "--method", "box", "--pack", pack, "-o", plain)]
    for args in runs:
        done = _cli(*args)
        assert done.returncode == 0, done.stderr
    assert "AO baked on TEXCOORD_1" in _cli("unwrap", torus_obj, "--method", "box", "--bake-ao", "--ao-rays", "4",
                                            "-o", tmp_path / "bare.glb").stdout
    for glb in (baked, unwrapped):
        info, attrs = _occlusion_info(glb)
        assert info["texCoord"] == 1 and "TEXCOORD_1" in attrs
        inner, outer = _inner_outer(glb)
        # the inner equator sees the ring across the hole (about a quarter of its hemisphere)
        assert inner.mean() < 0.85 and outer.mean() > 0.95, (glb.name, inner.mean(), outer.mean())
        assert np.percentile(inner, 90) < np.percentile(outer, 10)
    info, attrs = _occlusion_info(plain)  # without the flag: the pack's own occlusion, one UV set
    assert info.get("texCoord", 0) == 0 and "TEXCOORD_1" not in attrs
    reports = validate_many([baked, unwrapped, tmp_path / "bare.glb"])
    assert all(not problems(r) for r in reports), [problems(r) for r in reports]


def test_bad_ao_options_are_refused_by_the_stage():
    with pytest.raises(InputError, match="rays"):
        registry.make("bake.ao", rays=0)
    with pytest.raises(InputError, match="size"):
        registry.make("bake.ao", size=1000)
    with pytest.raises(InputError, match="distance"):
        registry.make("bake.ao", distance=-1.0)


@pytest.mark.slow
def test_bad_ao_flags_exit_2_before_any_work_naming_the_flag(torus_obj, tmp_path):
    done = _cli("unwrap", torus_obj, "--method", "box", "--bake-ao", "--ao-rays", "0", "-o", tmp_path / "x.glb")
    assert done.returncode == 2 and "--ao-rays" in done.stderr + done.stdout and not (tmp_path / "x.glb").exists()


def test_bake_ao_stage_needs_uv_set_0():
    from texprep.context import RunContext
    from texprep.types import Asset

    with pytest.raises(InputError, match="UV set 0"):
        registry.run([registry.make("bake.ao", rays=4)], Asset(torus()), RunContext())


@pytest.mark.slow
def test_white_furnace_is_uniform_apart_from_the_baked_ao(torus_obj, tmp_path):
    from scipy.ndimage import binary_erosion

    from texprep.render.camera import Camera
    from texprep.render.env import uniform_environment
    from texprep.render.job import load_asset
    from texprep.render.scene import Light, RenderOptions, map_defines, render
    from texprep.transfer.measure import screen_texels

    glb = tmp_path / "white.glb"  # no pack: white albedo, dielectric, roughness 1, and the baked AO
    done = _cli("unwrap", torus_obj, "--method", "box", "--bake-ao", "--ao-rays", "16", "-o", glb)
    assert done.returncode == 0, done.stderr
    cam, size = Camera.view("three-quarter"), 160
    with tempfile.TemporaryDirectory() as work:
        asset = load_asset(glb, work)
        assert "OCCLUSION1_MAP" in map_defines(asset)  # the renderer reads the map on TEXCOORD_1
        opts = RenderOptions(size=size, camera=cam, light=Light(intensity=0.0), tonemap=False, specular=0.0, samples=0)
        img = render(asset, uniform_environment(), opts).image
    c = img[..., 0].astype(float) / 255
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    mesh = _mesh_with_uv1(glb)
    occ = baked_image(glb, "occlusionTexture").astype(np.float32) / 255
    occ = occ if occ.ndim == 2 else occ[..., 0]
    seen, covered = screen_texels(mesh.replace(uvs=mesh.uvs1), occ, cam, size)
    inside = binary_erosion(covered, iterations=2)  # no silhouette pixels (blended with the sky)
    radiance, occ_px = lin[inside], seen[inside]
    assert radiance.std() / radiance.mean() > 0.05  # the hole is visibly darker ...
    ratio = radiance[occ_px > 0.3] / occ_px[occ_px > 0.3]
    assert abs(np.median(ratio) - 1.0) < 0.05 and ratio.std() < 0.05  # ... by exactly the baked AO


@pytest.mark.slow
def test_viewer_buffers_carry_texcoord_1_and_the_baked_ao(torus_obj, tmp_path):
    import json

    from texprep.types import Asset
    from texprep.view.prepare import write_buffers

    glb = tmp_path / "ao.glb"
    done = _cli("unwrap", torus_obj, "--method", "box", "--bake-ao", "--ao-rays", "4", "-o", glb)
    assert done.returncode == 0, done.stderr
    folder = tmp_path / "view"
    folder.mkdir()
    write_buffers(folder, glb, tmp_path / "work", Asset(_mesh_with_uv1(glb)))
    scene = json.loads((folder / "scene.json").read_text())
    part = scene["parts"][0]
    assert scene["uv1"] and "OCCLUSION1_MAP" in part["defines"] and "occlusion1_map" in part["maps"]
    # vertices (12 floats), indices, then TEXCOORD_1 (2 floats a vertex): what render.js reads
    n, i = scene["vertices"], scene["indices"]
    raw = (folder / "mesh.bin").read_bytes()
    assert len(raw) == n * 48 + i * 4 + n * 8
    uv1 = np.frombuffer(raw, np.float32, n * 2, n * 48 + i * 4).reshape(-1, 2)
    assert np.allclose(uv1, _mesh_with_uv1(glb).uvs1, atol=1e-6)
