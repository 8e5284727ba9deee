"""Mesh loading on real files: formats, fallbacks, normals, UVs, bad input, mesh_report."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from texprep.errors import InputError
from texprep.geometry.io import load_mesh
from texprep.geometry.normals import smooth_normals
from texprep.geometry.validate import mesh_report


@pytest.fixture(scope="module")
def models(data_dir):
    return data_dir / "models"


def _unit(n):
    return np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)


def test_ply_sphere_gets_outward_smooth_normals(models):
    m = load_mesh(models / "sphere.ply")
    assert (m.n_vertices, m.n_faces) == (642, 1280)
    assert m.uvs is None and _unit(m.normals)
    radial = m.positions / np.linalg.norm(m.positions, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", m.normals, radial).min() > 0.99
    assert m.name == "sphere"


def test_igea_tristrips_load_through_pymeshlab(models):
    path = models / "igea.ply"
    # trimesh 4-5 reads no faces from tristrips (hence the pymeshlab fallback); whichever reader
    # ends up reading it, the mesh is the file's: 268,686 triangles from its strips
    m = load_mesh(path)
    assert (m.n_vertices, m.n_faces) == (134345, 268686)
    assert _unit(m.normals) and np.isfinite(m.positions).all()


def test_obj_file_normals_are_kept(models):
    from trimesh.exchange.obj import load_obj

    path = models / "suzanne.obj"
    with open(path) as f:
        raw = next(iter(load_obj(f)["geometry"].values()))
    m = load_mesh(path)
    assert m.n_faces == 968  # 468 quads + 32 triangles, triangulated
    assert np.allclose(
        m.normals,
        raw["vertex_normals"] / np.linalg.norm(raw["vertex_normals"], axis=1, keepdims=True),
    )
    assert not np.allclose(m.normals, smooth_normals(m.positions, m.indices), atol=1e-3)


def _obj_vt(path):
    rows = [line.split()[1:3] for line in open(path) if line.startswith("vt ")]
    return np.array(rows, float)


def test_obj_uvs_and_quads(models):
    tri = load_mesh(models / "spot" / "spot_triangulated.obj")
    quad = load_mesh(models / "spot" / "spot_quadrangulated.obj")
    assert tri.n_faces == 5856 and quad.n_faces == 2 * 2928
    for m in (tri, quad):
        # 2,930 positions split to one vertex per (v, vt) pair: the UV seams survive
        assert m.uvs is not None and m.n_vertices == 3225
        # OBJ is already bottom-left: the UVs are the file's vt values, unflipped
        vt = _obj_vt(models / "spot" / "spot_triangulated.obj")
        assert np.allclose(np.unique(m.uvs, axis=0), np.unique(vt, axis=0))
        assert len(np.unique(m.positions, axis=0)) == 2930


def test_gltf_uvs_are_flipped_to_bottom_left(models):
    import pygltflib

    path = models / "polyhaven" / "crowbar_01" / "crowbar_01_1k.gltf"
    g = pygltflib.GLTF2().load(str(path))
    acc = g.accessors[g.meshes[0].primitives[0].attributes.TEXCOORD_0]
    view = g.bufferViews[acc.bufferView]
    blob = (path.parent / g.buffers[view.buffer].uri).read_bytes()
    offset = (view.byteOffset or 0) + (acc.byteOffset or 0)
    raw = np.frombuffer(blob, np.float32, acc.count * 2, offset).reshape(-1, 2)
    m = load_mesh(path)
    assert m.n_faces == 2300
    assert np.allclose(m.uvs[:, 0], raw[:, 0]) and np.allclose(m.uvs[:, 1], 1.0 - raw[:, 1])


def test_scene_merge_applies_transforms(data_dir, models):
    chest = load_mesh(models / "polyhaven" / "metal_tool_chest" / "metal_tool_chest_1k.gltf")
    assert chest.n_faces == 13360 and chest.uvs is not None
    box_path = data_dir / "gltf-reference" / "BoxTextured.glb"
    scene = trimesh.load(box_path, process=False)
    node = scene.graph.nodes_geometry[0]
    assert not np.allclose(scene.graph[node][0], np.eye(4))  # the file really has a transform
    box = load_mesh(box_path)
    assert np.allclose(box.positions.min(0), scene.bounds[0])
    assert np.allclose(box.positions.max(0), scene.bounds[1])
    # winding still matches the normals after the transform
    tm = trimesh.Trimesh(box.positions, box.indices, process=False)
    assert np.einsum("ij,ij->i", tm.face_normals, box.normals[box.indices[:, 0]]).min() > 0.99


def test_truck_parts_without_uvs_drop_uvs(data_dir):
    truck = load_mesh(data_dir / "gltf-reference" / "CesiumMilkTruck.glb")
    assert truck.n_faces == 3624 and truck.uvs is None


@pytest.mark.parametrize(
    "name, degenerate, repeated",
    [
        ("degenerate_edge.obj", 1, 1),
        ("zero_area_face.obj", 1, 0),
        ("zero_length_edge.obj", 1, 0),
        ("duplicate_edge.obj", 0, 0),
        ("double_sided.obj", 0, 0),
    ],
)
def test_xatlas_edge_cases_load_and_are_counted(models, name, degenerate, repeated):
    m = load_mesh(models / "xatlas-edge-cases" / name)
    r = mesh_report(m)
    assert r["degenerate_faces"] == degenerate and r["repeated_index_faces"] == repeated
    assert _unit(m.normals)


def test_mesh_report_on_real_meshes(models):
    bunny = mesh_report(load_mesh(models / "stanford-bunny.obj"))
    assert bunny["boundary_edges"] == 223 and bunny["n_faces"] == 69451
    assert bunny["connected_components"] == 1 and not bunny["closed"]
    suzanne = mesh_report(load_mesh(models / "suzanne.obj"))
    assert (suzanne["boundary_edges"], suzanne["non_manifold_edges"]) == (42, 1)
    nc = mesh_report(load_mesh(models / "not_convex.obj"))
    assert nc["non_manifold_edges"] == 12 and nc["n_faces"] == 96
    sphere = mesh_report(load_mesh(models / "sphere.ply"))
    assert sphere["closed"] and sphere["connected_components"] == 1
    assert sphere["surface_area"] == pytest.approx(4 * np.pi, rel=0.02)


def test_gazebo_loose_parts(models):
    m = load_mesh(models / "gazebo.obj")
    assert m.n_faces == 730
    r = mesh_report(m)
    # trimesh splits vertices per face normal; welded by position the pieces are far fewer
    ref = trimesh.load(models / "gazebo.obj", force="mesh", process=False)
    ref.merge_vertices(merge_norm=True)
    assert r["connected_components"] == ref.body_count > 1
    assert r["boundary_edges"] > 0


def _raises(path, fragment):
    with pytest.raises(InputError) as err:
        load_mesh(path)
    msg = str(err.value)
    assert str(path) in msg and fragment in msg and "\n" not in msg
    assert err.value.exit_code == 2


def test_bad_inputs(tmp_path):
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing here\n")
    _raises(empty, "empty")
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    _raises(nan, "NaN")
    inf = tmp_path / "inf.obj"
    inf.write_text("v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n")
    _raises(inf, "infinite")
    xyz = tmp_path / "cloud.xyz"
    xyz.write_text("0 0 0\n")
    _raises(xyz, "unsupported mesh format '.xyz'")
    _raises(tmp_path / "missing.obj", "not found")
    glb = tmp_path / "garbage.glb"
    glb.write_bytes(b"glTF\x02\x00\x00\x00garbage" * 7)
    _raises(glb, "cannot parse")
    ply = tmp_path / "garbage.ply"
    ply.write_bytes(b"\x00\x01 not a ply at all")
    _raises(ply, "cannot parse")
    _raises(tmp_path, "not a file")
