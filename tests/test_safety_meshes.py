"""Contained mesh inputs: every reader checks indices at the exact boundary, sizes before
reading, GLB/glTF structure before allocating; junk is one clear line (exit 2)."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from texprep.errors import InputError
from texprep.geometry.io import load_mesh
from texprep.geometry.obj import read_obj
from texprep.geometry.validate import check_unwrappable
from texprep.gltf import read as gltf_read
from texprep.gltf import write_glb
from texprep.types import Asset, Mesh

QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"  # N = 4 vertices


def _bad(path: Path, *fragments: str) -> str:
    with pytest.raises(InputError) as err:
        load_mesh(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg and err.value.exit_code == 2
    for f in fragments:
        assert f in msg, msg
    return msg


def _obj(tmp_path: Path, text: str, name: str = "m.obj") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# --- OBJ: 1-based; N is the last valid index, N+1 and 0 invalid, -N valid, -(N+1) invalid

@pytest.mark.parametrize("face", ["f 1 2 4", "f -4 -3 -1", "f 2 3 4"])
def test_obj_valid_boundary_indices(tmp_path, face):
    m = load_mesh(_obj(tmp_path, QUAD + face + "\n"))
    assert m.n_faces == 1
    a, b, c = (int(t) for t in face.split()[1:])
    want = [(i - 1 if i > 0 else 4 + i) for i in (a, b, c)]
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    np.testing.assert_array_equal(m.positions[m.indices[0]], quad[want])


@pytest.mark.parametrize(
    ("face", "fragment"),
    [
        ("f 1 2 5", "line 5: v index 5 is past the last one (the file has 4)"),
        ("f 0 1 2", "line 5: v index 0 is invalid"),
        ("f -5 -2 -1", "line 5: relative v index -5 reaches before the first one (4 defined"),
        ("f 1 2", "line 5: a face needs at least 3 corners"),
        ("f 1 2 x", "line 5: bad index 'x'"),
        ("f 1 2 3.5", "line 5: bad index '3.5'"),
    ],
)
def test_obj_invalid_indices_name_the_line(tmp_path, face, fragment):
    _bad(_obj(tmp_path, QUAD + face + "\n"), fragment)


@pytest.mark.parametrize(
    ("face", "fragment"),
    [
        ("f 1/1 2/2 3/3", None),  # vt index 3 of 3: the last valid one
        ("f 1/-3 2/-2 3/-1", None),
        ("f 1/1 2/2 3/4", "vt index 4 is past the last one (the file has 3)"),
        ("f 1/0 2/2 3/3", "vt index 0 is invalid"),
        ("f 1/-4 2/2 3/3", "relative vt index -4"),
        ("f 1//1 2//1 3//2", "vn index 2 is past the last one (the file has 1)"),
        ("f 1//-2 2//1 3//1", "relative vn index -2"),
    ],
)
def test_obj_vt_vn_boundaries(tmp_path, face, fragment):
    text = QUAD + "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n" + face + "\n"
    path = _obj(tmp_path, text)
    if fragment is None:
        m = load_mesh(path)
        np.testing.assert_array_equal(m.uvs[m.indices[0]], [[0, 0], [1, 0], [1, 1]])
    else:
        _bad(path, "line 9: " + fragment)


def test_relative_indices_give_the_same_mesh_as_absolute(tmp_path):
    # two quads, each face written right after its own vertices with -4..-1
    rel = QUAD + "f -4 -3 -2 -1\n" + QUAD.replace(" 0\n", " 2\n") + "f -4 -3 -2 -1\n"
    ab = QUAD + QUAD.replace(" 0\n", " 2\n") + "f 1 2 3 4\nf 5 6 7 8\n"
    a, b = load_mesh(_obj(tmp_path, rel, "r.obj")), load_mesh(_obj(tmp_path, ab, "a.obj"))
    assert a.n_faces == 4
    np.testing.assert_array_equal(a.positions[a.indices], b.positions[b.indices])
    assert a.positions[a.indices][2:, :, 2].tolist() == [[2, 2, 2]] * 2  # the second quad is at z=2


def test_obj_polygons_continuations_groups_materials(tmp_path):
    text = (
        "mtllib a.mtl b.mtl\no first\n" + QUAD + "v 0.5 1.5 0\n"
        "usemtl red\nf 1 2 3 \\\n 5 4\ng second\nusemtl blue\nf 1 2 3\n"
    )
    obj = read_obj(_obj(tmp_path, text))
    assert len(obj.faces) == 4  # a pentagon fans into 3 triangles, plus 1
    np.testing.assert_array_equal(obj.faces[:3], [[0, 1, 2], [0, 2, 4], [0, 4, 3]])
    assert obj.mtllibs == ["a.mtl", "b.mtl"]
    assert [obj.materials[i] for i in obj.face_material] == ["red"] * 3 + ["blue"]
    assert [obj.groups[i] for i in obj.face_group] == ["first"] * 3 + ["second"]
    assert obj.face_line.tolist() == [9, 9, 9, 13]  # the continued face starts on line 9


def test_obj_mixed_corners_still_check_every_index(tmp_path):
    # faces without vt drop the UVs, but a bad vt index elsewhere is still an error
    text = QUAD + "vt 0 0\nf 1/1 2/1 3/1\nf 1 2 3\n"
    m = load_mesh(_obj(tmp_path, text))
    assert m.uvs is None and m.n_faces == 2
    _bad(_obj(tmp_path, QUAD + "vt 0 0\nf 1/1 2/2 3/1\nf 1 2 3\n", "b.obj"),
         "line 6: vt index 2 is past the last one (the file has 1)")


def test_obj_bom_crlf_tabs(tmp_path):
    p = tmp_path / "w.obj"
    p.write_bytes(b"\xef\xbb\xbf" + QUAD.replace("\n", "\r\n").replace("v ", "v\t").encode() + b"f 1 2 3\r\n")
    m = load_mesh(p)
    assert m.n_vertices == 3 and m.n_faces == 1  # the first v line counts: index 1 is (0, 0, 0)
    np.testing.assert_array_equal(m.positions[m.indices[0]], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])


def test_obj_corners_split_where_vt_differs(tmp_path):
    # the same v with two vt values: two output vertices, so the UV seam stays
    text = QUAD + "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 5 5\nf 1/1 2/2 3/3\nf 1/5 3/3 4/4\n"
    m = load_mesh(_obj(tmp_path, text))
    assert m.n_vertices == 5
    assert {tuple(m.uvs[i]) for i in np.flatnonzero((m.positions == 0).all(axis=1))} == {(0, 0), (5, 5)}


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        (bytes(range(256)) * 40, "not a text OBJ file (it contains binary data)"),
        (b"hello world\nthis is not a mesh\n", "no vertices ('v' lines)"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces ('f' lines) among 3 vertices"),
        (b"v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", "line 2: bad number 'zero'"),
        (b"v 0 0\nf 1 1 1\n", "line 1: 'v' needs at least 3 numbers"),
    ],
)
def test_junk_obj_is_one_clear_line(tmp_path, data, fragment):
    p = tmp_path / "junk.obj"
    p.write_bytes(data)
    _bad(p, fragment)


def test_junk_obj_through_the_cli_exit_2(tmp_path):
    p = tmp_path / "junk.obj"
    p.write_bytes(os.urandom(4096) + b"\x00")
    out = tmp_path / "o.glb"
    res = subprocess.run([sys.executable, "-m", "texprep", "unwrap", str(p), "-m", "box", "-o", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "junk.obj" in lines[0] and "binary data" in lines[0]
    assert "charset_normalizer" not in res.stderr and not out.exists()


# --- trimesh as the reference on every real OBJ / glTF file

def _rows(pos, faces, uvs, normals):
    """Triangles as rows of corner attributes, sorted; each starts at its smallest corner
    (winding kept), so vertex order, face order and fan start do not matter."""
    cols = [pos]
    if uvs is not None:
        cols.append(uvs)
    if normals is not None:
        cols.append(normals / np.linalg.norm(normals, axis=1, keepdims=True))
    corner = np.round(np.concatenate(cols, axis=1)[faces], 4)  # (T, 3, k)
    rank = np.unique(corner.reshape(-1, corner.shape[2]), axis=0, return_inverse=True)[1].reshape(-1, 3)
    roll = (rank.argmin(axis=1)[:, None] + np.arange(3)) % 3
    rows = corner[np.arange(len(corner))[:, None], roll].reshape(len(corner), -1)
    return rows[np.lexsort(rows.T[::-1])]


def _same_triangles(a, b):
    ra, rb = _rows(*a), _rows(*b)
    assert ra.shape == rb.shape
    np.testing.assert_allclose(ra, rb, atol=2e-4)


def _trimesh_obj(path):
    from trimesh.exchange.obj import load_obj

    with open(path) as fh:
        geoms = list(load_obj(fh)["geometry"].values())
    out = []
    for g in geoms:
        faces = np.asarray(g["faces"])
        if faces.shape[1] == 4:
            faces = trimesh.geometry.triangulate_quads(faces)
        uv = getattr(g.get("visual"), "uv", None)
        out.append((np.asarray(g["vertices"], float), faces, None if uv is None else np.asarray(uv),
                    g.get("vertex_normals")))
    return out


def _concat(parts):
    offs = np.cumsum([0] + [len(p[0]) for p in parts])
    cat = lambda k: None if any(p[k] is None for p in parts) else np.concatenate([p[k] for p in parts])  # noqa: E731
    return cat(0), np.concatenate([p[1] + o for p, o in zip(parts, offs, strict=False)]), cat(2), cat(3)


def _real(data_dir, pattern):
    return sorted(p for p in data_dir.rglob(pattern))


def test_obj_reader_matches_trimesh_on_real_files(data_dir):
    files = _real(data_dir / "models", "*.obj")
    assert len(files) >= 10
    for path in files:
        ours = read_obj(path)
        ref = _concat(_trimesh_obj(path))
        assert len(ours.faces) == len(ref[1]), path
        assert (ours.uvs is None) == (ref[2] is None) and (ours.normals is None) == (ref[3] is None), path
        _same_triangles((ours.positions, ours.faces, ours.uvs, ours.normals), ref)


def test_gltf_reader_matches_trimesh_on_real_files(data_dir):
    files = _real(data_dir, "*.gltf") + _real(data_dir, "*.glb")
    assert len(files) >= 6
    for path in files:
        mesh = load_mesh(path)
        scene = trimesh.load(path, process=False)
        parts = []
        for node in scene.graph.nodes_geometry:
            transform, name = scene.graph[node]
            g = scene.geometry[name]
            pos = trimesh.transformations.transform_points(g.vertices, transform)
            faces = np.asarray(g.faces)
            if np.linalg.det(transform[:3, :3]) < 0:
                faces = faces[:, [0, 2, 1]]
            uv = getattr(g.visual, "uv", None)
            parts.append((pos, faces, None if uv is None or len(uv) != len(pos) else np.asarray(uv), None))
        ref = _concat(parts)
        assert mesh.n_faces == len(ref[1]), path
        assert (mesh.uvs is None) == (ref[2] is None), path
        _same_triangles((mesh.positions, mesh.indices, mesh.uvs, None), ref)


def test_own_glb_without_texture_keeps_its_uvs(tmp_path):
    # was: load_mesh dropped the UVs of texprep's own untextured output
    ico = trimesh.creation.icosphere(subdivisions=1)
    uv = ico.vertices[:, :2] * 0.5 + 0.5
    glb = write_glb(Asset(Mesh(ico.vertices, ico.faces, None, uv, name="ico")), tmp_path / "ico.glb")
    m = load_mesh(glb)
    np.testing.assert_allclose(m.uvs, uv, atol=1e-6)
    res = subprocess.run([sys.executable, "-m", "texprep", "report", str(glb), "--methods", "as-is",
                          "--no-figures", "--json", "-o", str(tmp_path / "rep")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "no UVs" not in res.stdout + res.stderr


# --- glTF / GLB structure

def _glb(doc: dict, bin_data: bytes = b"") -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    out = struct.pack("<II", len(js), 0x4E4F534A) + js
    if bin_data:
        bin_data += b"\0" * (-len(bin_data) % 4)
        out += struct.pack("<II", len(bin_data), 0x004E4942) + bin_data
    return struct.pack("<4sII", b"glTF", 2, 12 + len(out)) + out


def _tri_doc(n_bin: int, count: int = 3, indices: list[int] | None = None) -> tuple[dict, bytes]:
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    idx = np.array(indices or [0, 1, 2], np.uint32).tobytes()
    data = pos + idx
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": n_bin or len(data)}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": len(idx)}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": count, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5125, "count": len(idx) // 4, "type": "SCALAR"},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
    }
    return doc, data


def test_minimal_glb_loads_and_boundary_index(tmp_path):
    doc, data = _tri_doc(0, indices=[0, 1, 2])
    ok = tmp_path / "ok.glb"
    ok.write_bytes(_glb(doc, data))
    assert load_mesh(ok).n_faces == 1  # index 2 of 3 vertices: the last valid one
    doc, data = _tri_doc(0, indices=[0, 1, 3])
    bad = tmp_path / "bad.glb"
    bad.write_bytes(_glb(doc, data))
    _bad(bad, "index 3 is past the last vertex (it has 3)")


def test_glb_header_and_chunks_are_checked(tmp_path):
    doc, data = _tri_doc(0)
    good = _glb(doc, data)
    cases = {
        "long.glb": (good + b"\0\0\0\0", "header says"),  # header length != file size
        "short.glb": (good[:-4], "header says"),
        "chunk.glb": (good[:12] + struct.pack("<II", 10**6, 0x4E4F534A) + good[20:], "runs past the end"),
        "odd.glb": (good[:12] + struct.pack("<II", len(good) - 21, 0x4E4F534A) + good[20:-1]
                    + b"", "header says"),
    }
    for name, (raw, fragment) in cases.items():
        p = tmp_path / name
        p.write_bytes(raw)
        _bad(p, fragment)
    # a chunk length that is not a multiple of 4, with a consistent header
    js = json.dumps(doc).encode() + b"  "
    js = js + b" " * ((-len(js) % 4) + 1)  # one byte off alignment
    raw = struct.pack("<4sII", b"glTF", 2, 20 + len(js)) + struct.pack("<II", len(js), 0x4E4F534A) + js
    p = tmp_path / "unaligned.glb"
    p.write_bytes(raw)
    _bad(p, "not a multiple of 4")


def test_json_chunk_cap(tmp_path, monkeypatch):
    doc, data = _tri_doc(0)
    doc["extras"] = {"pad": "x" * 5000}
    p = tmp_path / "big.glb"
    p.write_bytes(_glb(doc, data))
    assert load_mesh(p).n_faces == 1
    monkeypatch.setattr(gltf_read, "MAX_JSON_BYTES", 4096)
    _bad(p, "JSON chunk is", "limit 4,096")


def test_huge_accessor_count_is_refused_before_allocating(tmp_path):
    doc, data = _tri_doc(0, count=10**12)
    p = tmp_path / "huge.glb"
    p.write_bytes(_glb(doc, data))
    _bad(p, "accessor 0: 1,000,000,000,000 elements", "its bufferView has 36")
    doc, data = _tri_doc(0)
    doc["bufferViews"][0]["byteLength"] = 10**9  # the view runs past the buffer
    p.write_bytes(_glb(doc, data))
    _bad(p, "bufferView 0", "run past its buffer")
    doc, data = _tri_doc(10**9)  # the buffer claims more than the BIN chunk holds
    p.write_bytes(_glb(doc, data))
    _bad(p, "declares byteLength 1,000,000,000")


def _gltf_with_uri(tmp_path: Path, uri: str) -> Path:
    doc, data = _tri_doc(0)
    doc["buffers"][0]["uri"] = uri
    sub = tmp_path / "model"
    sub.mkdir(exist_ok=True)
    (sub / "tri.bin").write_bytes(data)
    (tmp_path / "outside.bin").write_bytes(data)
    p = sub / "tri.gltf"
    p.write_text(json.dumps(doc))
    return p


def test_external_buffers_stay_in_the_folder(tmp_path):
    assert load_mesh(_gltf_with_uri(tmp_path, "tri.bin")).n_faces == 1
    for uri in ("../outside.bin", str(tmp_path / "outside.bin"), "file:///etc/passwd", "sub/../../outside.bin"):
        _bad(_gltf_with_uri(tmp_path, uri), "must be a relative path inside the glTF's folder")
    link = tmp_path / "model" / "link.bin"
    link.symlink_to(tmp_path / "outside.bin")
    _bad(_gltf_with_uri(tmp_path, "link.bin"), "leads outside the glTF's folder")
    _bad(_gltf_with_uri(tmp_path, "missing.bin"), "not found next to the glTF")


def test_node_hierarchy_transforms_compose(tmp_path):
    doc, data = _tri_doc(0)
    doc["nodes"] = [
        {"children": [1], "translation": [10, 0, 0]},
        {"mesh": 0, "scale": [2, 2, 2]},
        {"mesh": 0, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 5, 1]},
    ]
    doc["scenes"] = [{"nodes": [0, 2]}]
    p = tmp_path / "tree.glb"
    p.write_bytes(_glb(doc, data))
    m = load_mesh(p)
    tri = m.positions[m.indices]
    np.testing.assert_allclose(tri[0], [[10, 0, 0], [12, 0, 0], [10, 2, 0]])
    np.testing.assert_allclose(tri[1], [[0, 0, 5], [1, 0, 5], [0, 1, 5]])
    doc["nodes"][1]["children"] = [0]  # a cycle
    p.write_bytes(_glb(doc, data))
    _bad(p, "cycle in the node tree")


# --- PLY / OFF / STL boundaries (0-based: N-1 is the last valid index)

PLY = (
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    "0 0 0\n1 0 0\n0 1 0\n3 0 1 {last}\n"
)


def test_ply_boundary(tmp_path):
    p = tmp_path / "m.ply"
    p.write_text(PLY.format(last=2))
    assert load_mesh(p).n_faces == 1
    p.write_text(PLY.format(last=3))
    _bad(p, "refer to vertices that do not exist (the mesh has 3 vertices)")


@pytest.mark.parametrize(("last", "ok"), [(2, True), (3, False), (-1, False)])
def test_off_boundary(tmp_path, last, ok):
    p = tmp_path / "m.off"
    p.write_text(f"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 {last}\n")
    code = (
        "import sys\nfrom texprep.errors import InputError\nfrom texprep.geometry.io import load_mesh\n"
        "try:\n    print('OK', load_mesh(sys.argv[1]).n_faces)\nexcept InputError as e:\n    print('INPUT', e)\n"
    )
    res = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("OK 1" if ok else "INPUT"), res.stdout
    if not ok:
        assert "line 6: vertex index" in res.stdout and "outside 0..2 do not exist" in res.stdout


def _stl(path: Path, count: int, n_tri: int) -> None:
    tri = struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0)
    path.write_bytes(b"\0" * 80 + struct.pack("<I", count) + tri * n_tri)


def test_stl_triangle_count_must_match_the_size(tmp_path):
    p = tmp_path / "m.stl"
    _stl(p, 2, 2)
    assert load_mesh(p).n_faces == 2
    _stl(p, 3, 2)  # the header promises one more triangle than the file has
    _bad(p, "binary STL header says 3 triangles (234 bytes) but the file has 184 bytes")
    p.write_bytes(b"\0" * 40)
    _bad(p, "not an STL file")


# --- sizes, ranges, degenerate meshes

def test_size_is_checked_before_reading(tmp_path, monkeypatch):
    sparse = tmp_path / "huge.stl"
    with open(sparse, "wb") as fh:
        fh.truncate(2 << 30)  # 2 GiB of nothing, no disk used: must not be read at all
    _bad(sparse, "over the 1,073,741,824-byte limit", "TEXPREP_MAX_MESH_BYTES")
    small = _obj(tmp_path, QUAD + "f 1 2 3\n")
    monkeypatch.setenv("TEXPREP_MAX_MESH_BYTES", "20")
    _bad(small, "over the 20-byte limit")
    for junk in ("lots", "inf", "-5"):
        monkeypatch.setenv("TEXPREP_MAX_MESH_BYTES", junk)
        with pytest.raises(InputError, match=f"TEXPREP_MAX_MESH_BYTES='{junk}' is not a positive"):
            load_mesh(small)
    monkeypatch.delenv("TEXPREP_MAX_MESH_BYTES")
    assert load_mesh(small, max_bytes=10**6).n_faces == 1
    with pytest.raises(InputError, match="over the 10-byte limit"):
        load_mesh(small, max_bytes=10)


def test_absurd_coordinates_are_refused_at_load(tmp_path):
    # was: LinAlgError deep in a projection for 1e308
    _bad(_obj(tmp_path, "v 0 0 0\nv 1e308 0 0\nv 0 1 0\nf 1 2 3\n"), "beyond ±1e+150")
    _bad(_obj(tmp_path, "v 0 0 0\nv 1e200 0 0\nv 0 -1e200 0\nf 1 2 3\n"), "beyond ±1e+150")
    _bad(_obj(tmp_path, "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n"), "NaN or infinite")
    m = load_mesh(_obj(tmp_path, "v 0 0 0\nv 1e149 0 0\nv 0 0 1e149\nf 1 2 3\n"))
    assert np.isfinite(np.sum(np.ptp(m.positions, axis=0) ** 2))
    np.testing.assert_allclose(m.normals, [[0, -1, 0]] * 3)  # computed, not the +Z fallback


def test_all_degenerate_is_nothing_to_unwrap(tmp_path):
    flat = load_mesh(_obj(tmp_path, "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\nf 1 1 2\n"))
    with pytest.raises(InputError, match=r"all 3 faces are degenerate \(zero area\): nothing to unwrap"):
        check_unwrappable(flat, "flat.obj")
    good = load_mesh(_obj(tmp_path, QUAD + "f 1 2 3\nf 1 1 2\n", "g.obj"))
    check_unwrappable(good)  # one real face is enough


def test_off_variants_and_polygons(tmp_path):
    p = tmp_path / "m.off"
    # header counts on the header line, a quad with colour values, a comment
    p.write_text("OFF 4 2 0\n# corners\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3 255 0 0\n3 3 2 1\n")
    m = load_mesh(p)
    assert m.n_faces == 3
    np.testing.assert_array_equal(m.indices, [[0, 1, 2], [0, 2, 3], [3, 2, 1]])
    p.write_text("3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")  # no header word at all
    assert load_mesh(p).n_faces == 1
    p.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1.5\n")
    _bad(p, "line 6: vertex index 1.5: is not an integer")
    p.write_text("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    _bad(p, "OFF header promises 3 vertices and 2 faces")
    p.write_bytes(os.urandom(2000) + b"\x00")
    _bad(p, "not a text OFF file")


def test_strips_fans_points_and_refused_extensions(tmp_path):
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32).tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": 48}],
        "bufferViews": [{"buffer": 0, "byteLength": 48}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "mode": 5},
                                   {"attributes": {"POSITION": 0}, "mode": 6},
                                   {"attributes": {"POSITION": 0}, "mode": 0}]}],
    }
    p = tmp_path / "modes.glb"
    p.write_bytes(_glb(doc, pos))
    m = load_mesh(p)
    tri = m.positions[m.indices][:, :, :2].tolist()
    # strip 0 1 2 3 -> (0 1 2), (2 1 3) with the winding kept; fan -> (0 1 2), (0 2 3); points skipped
    assert tri == [[[0, 0], [1, 0], [0, 1]], [[0, 1], [1, 0], [1, 1]],
                   [[0, 0], [1, 0], [0, 1]], [[0, 0], [0, 1], [1, 1]]]
    doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    p.write_bytes(_glb(doc, pos))
    _bad(p, "compressed geometry (KHR_draco_mesh_compression) is not supported")
    doc.pop("extensionsRequired")
    doc["asset"]["version"] = "1.0"
    p.write_bytes(_glb(doc, pos))
    _bad(p, "glTF version 1.0 is not supported")
    p.write_bytes(b"{not json")
    _bad(p, "not a GLB file")
    g = tmp_path / "bad.gltf"
    g.write_bytes(b"{not json")
    _bad(g, "not a glTF file (bad JSON")
