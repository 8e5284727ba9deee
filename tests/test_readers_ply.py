"""texprep's binary PLY reader against the old path (trimesh, pymeshlab for strips) it replaces
for common layouts: the same arrays on real and written files, the same clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from texprep.errors import InputError
from texprep.geometry import io as mesh_io
from texprep.geometry.io import load_mesh
from texprep.geometry.ply import read_ply, strip_triangles


def _write_ply(path, pos, faces, normals=None, uvs=None, order="<", extra_before=False,
               uv_names=("s", "t"), tail=b""):
    cols = [("x", pos[:, 0]), ("y", pos[:, 1]), ("z", pos[:, 2])]
    if normals is not None:
        cols += [(n, normals[:, j]) for j, n in enumerate(("nx", "ny", "nz"))]
    if uvs is not None:
        cols += [(n, uvs[:, j]) for j, n in enumerate(uv_names)]
    vert = np.empty(len(pos), [(n, order + "f4") for n, _ in cols])
    for n, c in cols:
        vert[n] = c
    k = faces.shape[1]
    face = np.empty(len(faces), [("n", "u1"), ("i", order + "i4", (k,))])
    face["n"], face["i"] = k, faces
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[order]
    head = f"ply\nformat {fmt} 1.0\ncomment written by a test\n"
    body = b""
    if extra_before:  # a fixed-size element ahead of the vertices must be skipped exactly
        head += "element camera 2\nproperty double focal\nproperty uchar id\n"
        body += np.zeros(2, [("f", order + "f8"), ("i", "u1")]).tobytes()
    head += f"element vertex {len(pos)}\n" + "".join(f"property float {n}\n" for n, _ in cols)
    head += f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    path.write_bytes(head.encode() + body + vert.tobytes() + face.tobytes() + tail)
    return path


def _old_path(path):
    """The mesh as load_mesh read PLY before: trimesh, then pymeshlab for what it cannot read."""
    parts = mesh_io._read_other(path, ".ply")
    return mesh_io._merge(parts, path)


def _same(a, b, atol=1e-6):
    np.testing.assert_allclose(a.positions, b.positions, atol=atol)
    np.testing.assert_array_equal(a.indices, b.indices)
    for name in ("normals", "uvs"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_allclose(x, y, atol=atol, err_msg=name)


@pytest.fixture(scope="module")
def bunny(data_dir):
    return load_mesh(data_dir / "models" / "stanford-bunny.obj")


@pytest.mark.parametrize("order", ["<", ">"])
@pytest.mark.parametrize("attrs", ["plain", "normals+uv"])
def test_written_bunny_same_as_trimesh(tmp_path, bunny, order, attrs):
    rich = attrs == "normals+uv"
    uv = (bunny.positions[:, :2] - bunny.positions[:, :2].min(0)) * 3.0 if rich else None
    path = _write_ply(tmp_path / "b.ply", bunny.positions, bunny.indices,
                      bunny.normals if rich else None, uv, order, extra_before=True)
    assert read_ply(path, path.read_bytes()) is not None  # the fast reader, not a fallback
    new = load_mesh(path)
    _same(new, _old_path(path))
    assert (new.n_vertices, new.n_faces) == (bunny.n_vertices, bunny.n_faces)
    assert (new.uvs is not None) == rich


def test_quads_fan_triangulated_like_trimesh(tmp_path):
    g = np.stack(np.meshgrid(np.arange(4.0), np.arange(3.0), indexing="ij"), -1).reshape(-1, 2)
    pos = np.column_stack([g, np.sin(g[:, 0])])
    quads = np.array([[i * 3 + j, (i + 1) * 3 + j, (i + 1) * 3 + j + 1, i * 3 + j + 1]
                      for i in range(3) for j in range(2)])
    path = _write_ply(tmp_path / "q.ply", pos, quads, uv_names=("u", "v"))
    new = load_mesh(path)
    assert new.n_faces == 2 * len(quads)
    area = 0.5 * np.linalg.norm(np.cross(new.positions[new.indices[:, 1]] - new.positions[new.indices[:, 0]],
                                         new.positions[new.indices[:, 2]] - new.positions[new.indices[:, 0]]), axis=1)
    assert (area > 0).all()
    old = _old_path(path)
    rows = lambda m: np.sort(np.sort(m.indices, 1), 0)  # noqa: E731  triangles as sets
    assert rows(new).shape == rows(old).shape
    np.testing.assert_allclose(new.positions, old.positions)


def test_igea_tristrips_same_as_pymeshlab(data_dir):
    path = data_dir / "models" / "igea.ply"
    assert read_ply(path, path.read_bytes()) is not None
    new = load_mesh(path)
    positions, faces, n, _ = mesh_io._meshlab_arrays(str(path))

    def canon(f):  # rotate each triangle to start at its smallest index: winding is kept
        r = np.argmin(f, 1)
        f = np.stack([f[np.arange(len(f)), (r + i) % 3] for i in range(3)], 1)
        return f[np.lexsort(f.T[::-1])]

    np.testing.assert_array_equal(canon(new.indices), canon(faces))
    np.testing.assert_allclose(new.positions, positions, atol=1e-6)


def test_strip_restart_and_parity():
    # strip 0 1 2 3, restart, strip 4 5 6 (a repeated corner makes no triangle)
    tri = strip_triangles(np.array([0, 1, 2, 3, -1, 4, 5, 6, 6, 7]))
    assert tri.tolist() == [[0, 1, 2], [2, 1, 3], [4, 5, 6]]


def test_other_layouts_fall_back_to_trimesh(tmp_path, data_dir):
    ascii_ply = data_dir / "models" / "sphere.ply"
    assert read_ply(ascii_ply, ascii_ply.read_bytes()) is None
    assert load_mesh(ascii_ply).n_faces == 1280
    # polygons of mixed size: one triangle, one quad
    head = (b"ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\n"
            b"property float y\nproperty float z\nelement face 2\n"
            b"property list uchar int vertex_indices\nend_header\n")
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]], "<f4")
    body = pos.tobytes() + bytes([3]) + np.array([1, 4, 2], "<i4").tobytes()
    body += bytes([4]) + np.array([0, 1, 2, 3], "<i4").tobytes()
    path = tmp_path / "mixed.ply"
    path.write_bytes(head + body)
    assert read_ply(path, path.read_bytes()) is None
    assert load_mesh(path).n_faces == 3


@pytest.mark.parametrize("bad", [-1, 3])
def test_out_of_range_index_is_one_line(tmp_path, bad):
    pos = np.eye(3)
    path = _write_ply(tmp_path / "bad.ply", pos, np.array([[0, 1, bad]]))
    with pytest.raises(InputError) as err:
        load_mesh(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg and "do not exist" in msg


@pytest.mark.parametrize("keep", [2000, -5000])
def test_truncated_file_is_one_line(tmp_path, bunny, keep):
    # cut in the vertices, and in the faces
    path = _write_ply(tmp_path / "cut.ply", bunny.positions, bunny.indices)
    path.write_bytes(path.read_bytes()[:keep])
    with pytest.raises(InputError) as err:
        load_mesh(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg and "shorter than its header" in msg
