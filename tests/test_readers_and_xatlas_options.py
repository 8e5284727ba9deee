"""Readers' index and transform checks (PLY, OFF, glTF nodes, STL welding) and xatlas's scale options."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from texprep.errors import InputError
from texprep.geometry.io import load_mesh
from texprep.geometry.xatlas_unwrap import XatlasOptions, _xatlas_scale, xatlas_layout
from texprep.types import Mesh

PLY_HEAD = (
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
    "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
)


@pytest.mark.parametrize("face", ["3 0 1 9", "3 0 1 -1"])
def test_ply_face_index_out_of_range_is_input_error(tmp_path, face):
    # was: IndexError / ValueError deep in the projection, exit code 1 ("internal")
    path = tmp_path / "bad.ply"
    path.write_text(PLY_HEAD + face + "\n")
    with pytest.raises(InputError, match="refer to vertices that do not exist"):
        load_mesh(path)


def test_off_face_index_out_of_range_is_input_error_and_survives(tmp_path):
    # was: trimesh fails, the pymeshlab fallback reads the bad index, then the process aborts
    # (free(): invalid size) after an internal IndexError
    path = tmp_path / "bad.off"
    path.write_text("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 7\n")
    code = (
        "import sys\nfrom texprep.errors import InputError\nfrom texprep.geometry.io import load_mesh\n"
        "try:\n    load_mesh(sys.argv[1])\nexcept InputError as e:\n    print('INPUT', e)\n"
    )
    res = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "INPUT" in res.stdout and "do not exist" in res.stdout


def _scene_glb(path, transforms):
    scene = trimesh.Scene()
    for i, t in enumerate(transforms):
        geom = trimesh.creation.icosphere(subdivisions=1)
        _ = geom.vertex_normals
        scene.add_geometry(geom, node_name=f"n{i}", transform=np.asarray(t, float))
    path.write_bytes(trimesh.exchange.gltf.export_glb(scene, include_normals=True))


def test_zero_scale_node_with_normals_loads(tmp_path):
    # was: "cannot parse mesh: LinAlgError: Singular matrix" for the whole file
    path = tmp_path / "hidden.glb"
    shifted = np.eye(4)
    shifted[:3, 3] = (3, 0, 0)
    _scene_glb(path, [np.diag([0.0, 0.0, 0.0, 1.0]), shifted])
    mesh = load_mesh(path)
    assert mesh.n_faces == 160 and np.isfinite(mesh.normals).all()
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)


def test_node_transform_normals_stay_outward(tmp_path):
    path = tmp_path / "mirror.glb"
    _scene_glb(path, [np.diag([-1.0, 1.0, 1.0, 1.0]), np.diag([3.0, 1.0, 1.0, 1.0])])
    mesh = load_mesh(path)
    half = mesh.n_vertices // 2
    for part in (slice(0, half), slice(half, None)):
        p, n = mesh.positions[part], mesh.normals[part]
        assert (np.sum(n * (p - p.mean(axis=0)), axis=1) > 0).all()


def test_stl_is_welded_not_a_triangle_soup(tmp_path):
    # was: one vertex per triangle corner, so flat-shaded normals and 3x the vertices
    sphere = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / "s.stl"
    sphere.export(path)
    mesh = load_mesh(path)
    assert mesh.n_faces == len(sphere.faces)
    assert mesh.n_vertices == len(sphere.vertices)
    p = mesh.positions / np.linalg.norm(mesh.positions, axis=1, keepdims=True)
    assert (np.sum(mesh.normals * p, axis=1) > 0.99).all()  # smooth, not per-face


def test_xatlas_scale_is_a_power_of_two_into_range():
    assert _xatlas_scale(1.5) == 1.0 and _xatlas_scale(2.0**16) == 1.0
    for extent in (1e-9, 2e-3, 0.7, 1e5, 1e12):
        s = _xatlas_scale(extent)
        assert np.log2(s) == int(np.log2(s))
        assert 1.0 <= extent * s <= 2.0**16


@pytest.mark.parametrize("scale", [2e-3, 1e-9])
def test_xatlas_unwraps_small_meshes(scale):
    # was: "xatlas made no charts (every face degenerate?)" for a sphere 4 mm across
    ico = trimesh.creation.icosphere(subdivisions=2)
    mesh = Mesh(ico.vertices * scale + 1e3 * scale, np.asarray(ico.faces), None, None, name="small")
    layout = xatlas_layout(mesh, isolate=False, tile_size=scale)
    assert layout.stats["n_charts"] > 0 and layout.stats["ignored_faces"] == 0
    assert np.isfinite(layout.uv).all()
    # tiles mode: UV area = 3D area / tile_size^2, at any scale
    tri = layout.uv[layout.indices]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    np.testing.assert_allclose(uv_area, ico.area, rtol=1e-3)
    assert layout.stats["rescaled_charts"] == 0  # xatlas's texels_per_unit is in world units


def test_xatlas_world_unit_options_follow_the_scale():
    ico = trimesh.creation.icosphere(subdivisions=2)
    scale = 1e-3
    mesh = Mesh(ico.vertices * scale, np.asarray(ico.faces), None, None, name="small")
    limit = ico.area * scale**2 / 20
    layout = xatlas_layout(mesh, isolate=False, options=XatlasOptions(max_chart_area=limit))
    area = trimesh.Trimesh(mesh.positions, mesh.indices, process=False).area_faces
    assert np.bincount(layout.chart_ids, area).max() <= limit * 1.05
    assert layout.stats["options"]["max_chart_area"] == limit


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "texprep", "unwrap", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_cli_auto_passes_packing_options_and_other_methods_reject_them(tmp_path):
    src = tmp_path / "ico.obj"
    trimesh.creation.icosphere(subdivisions=1).export(src)
    out = tmp_path / "ico.glb"
    # was: auto silently ran its chart method with its defaults
    res = _cli(src, "-m", "auto", "--padding", "3", "--resolution", "256", "-o", out, "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["uv_stats"]["auto"]["errors"] == {}
    assert summary["method"] == "atlas"  # lowest L2 on a sphere
    assert summary["uv_stats"]["options"]["padding"] == 3
    # auto compares atlas, not xatlas: an xatlas-only option would be ignored, so it is refused
    refused = tmp_path / "refused.glb"
    res = _cli(src, "-m", "auto", "--xatlas-opt", "max_iterations=2", "-o", refused)
    assert res.returncode == 2 and "xatlas options" in res.stderr and not refused.exists()
    out.unlink()
    # was: --padding silently ignored for box
    res = _cli(src, "-m", "box", "--padding", "3", "-o", out)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "xatlas options" in res.stderr and not out.exists()
