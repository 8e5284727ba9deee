"""The OBJ reader's fast path (uniform f lines) against its general path and against trimesh.

Every real and every feature / malformed file is read twice: as written, and with one f line
made irregular (a doubled space) so the general path reads it; both must give the same arrays
and the same error. Real and feature files are also compared with trimesh's loader.
"""

from __future__ import annotations

import io
import re

import numpy as np
import pytest
import trimesh

from texprep.errors import InputError
from texprep.geometry.obj import general as objmod
from texprep.geometry.obj import read_obj

FIELDS = ("positions", "faces", "uvs", "normals", "face_line", "face_material", "face_group")

GRID = "".join(f"v {x} {y} {0.1 * x * y}\n" for y in range(3) for x in range(3))
UVS = "".join(f"vt {x / 2} {y / 2}\n" for y in range(3) for x in range(3))
NORMALS = "vn 0 0 1\nvn 0 0.6 0.8\n"
QUADS = [(1, 2, 5, 4), (2, 3, 6, 5), (4, 5, 8, 7), (5, 6, 9, 8)]


def _faces(fmt, quads=QUADS, tris=False):
    out = []
    for q in quads:
        polys = [(q[0], q[1], q[2]), (q[0], q[2], q[3])] if tris else [q]
        for p in polys:
            out.append("f " + " ".join(fmt(i) for i in p) + "\n")
    return "".join(out)


FEATURES = {
    "triangles": GRID + _faces(str, tris=True),
    "quads": GRID + _faces(str),
    "v/vt": GRID + UVS + _faces(lambda i: f"{i}/{i}", tris=True),
    "v//vn": GRID + NORMALS + _faces(lambda i: f"{i}//{1 + i % 2}", tris=True),
    "v/vt/vn quads": GRID + UVS + NORMALS + _faces(lambda i: f"{i}/{i}/{1 + i % 2}"),
    "seams": GRID + UVS + _faces(lambda i: f"{i}/{10 - i}", tris=True),
    "v/vt and v//vn mixed": GRID + UVS + NORMALS + "f 1/1 2/2 5/5\nf 1//1 5//2 4//1\n",
    "negative": GRID + _faces(lambda i: str(i - 10), tris=True),
    "pentagon + triangle": GRID + "f 1 2 3 6 5\nf 4 5 8\n",
    "triangles, quads, a hexagon with vt": GRID + UVS + "f 1/1 2/2 5/5\nf 2/2 3/3 6/6 5/5\n"
    "f 4/4 5/5 6/6 9/9 8/8 7/7\n",
    "groups, materials": "mtllib a.mtl b.mtl\n" + GRID + "o left\nusemtl red\n"
    + _faces(str, QUADS[:2], tris=True) + "g right\nusemtl blue # a comment\n"
    + _faces(str, QUADS[2:], tris=True),
    "comments, continuation, crlf, tabs": ("# header\n" + GRID + "f 1 2 \\\n 5 # tail\n"
                                           "f\t2 3 6\r\nf 4 5 8\nf 5 6 9\n"),
    "indented": GRID.replace("\nv", "\n  v") + _faces(str, tris=True),
    "vertex colours, vt with w": GRID.replace("\n", " 0.5 0.25 1\n") + UVS.replace("\n", " 0\n")
    + _faces(lambda i: f"{i}/{i}", tris=True),
}

MALFORMED = {
    "v past the end": (GRID + _faces(str, tris=True) + "f 1 2 10\n", "v index 10 is past the last one"),
    "vt past the end": (GRID + UVS + _faces(lambda i: f"{i}/{i}", tris=True).replace("/9", "/99"),
                        "vt index 99 is past the last one"),
    "index 0": (GRID + "f 0 1 2\n" + _faces(str, tris=True), "v index 0 is invalid"),
    "relative too far": (GRID + _faces(lambda i: str(i - 10), tris=True).replace("-1 ", "-10 "),
                         "relative v index -10"),
    "bad index": (GRID + _faces(str, tris=True) + "f 1 2 x\n", "bad index 'x'"),
    "float index": (GRID + _faces(str, tris=True) + "f 1 2 3.5\n", "bad index"),
    "two corners": (GRID + _faces(str, tris=True) + "f 1 2\n", "a face needs at least 3 corners"),
    "four fields": (GRID + UVS + NORMALS + "f 1/1/1/1 2/2/2/2 3/3/3/3\n", "more than 3 fields"),
    "bad number": (GRID + "v 1 2 nope\n" + _faces(str, tris=True), "bad number 'nope'"),
    "no faces": (GRID, "no faces"),
    # shapes the fast face check must refuse (left to the general path's error)
    "v//vn with an empty vn": (GRID + NORMALS + "f 1//1 2// 3//2\n", "bad index '2//'"),
    "v/vt/vn with an empty vt": (GRID + UVS + NORMALS + "f 1/1/1 2//2 3/3/3\nf 1/1/1 2/2/2/ 3/3/3\n",
                                 "more than 3 fields"),
    "a plus sign": (GRID + _faces(str, tris=True) + "f 1 2 +x\n", "bad index '+x'"),
    "a number of dots": (GRID + "v 1 2 .\n" + _faces(str, tris=True), "bad number '.'"),
    "two corners among polygons": (GRID + "f 1 2 3 4\nf 5 6\n" + _faces(str, tris=True),
                                   "a face needs at least 3 corners"),
}


def _irregular(text: str) -> str:
    """``text`` with its last f line given a doubled space: the general path must read it."""
    head, sep, tail = text.rpartition("\nf ")
    assert sep, "no f line to perturb"
    return head + "\nf  " + tail


def _same(a, b):
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert (a.materials, a.groups, a.mtllibs) == (b.materials, b.groups, b.mtllibs)


def _rows(pos, faces, uvs=None, normals=None):
    """Each triangle as its sorted corner rows (position, uv, normal): order-free comparison."""
    cols = [pos] + [a for a in (uvs, normals) if a is not None]
    corner = np.concatenate(cols, axis=1)[faces]  # (T, 3, d)
    rows = np.round(corner.reshape(-1, corner.shape[2]), 5).reshape(corner.shape)
    return np.array([sorted(map(tuple, t)) for t in rows])  # corners of a triangle sorted too


def _trimesh_rows(text: str, with_uv: bool, with_vn: bool):
    """(triangle rows as trimesh's OBJ loader reads ``text``, uv kept, normals kept)."""
    from trimesh.exchange.obj import load_obj

    rows, kept_uv, kept_vn = [], True, True
    for g in load_obj(io.StringIO(text), maintain_order=True)["geometry"].values():
        faces = np.asarray(g["faces"])
        if faces.shape[1] == 4:
            faces = trimesh.geometry.triangulate_quads(faces)
        # trimesh drops the UVs and normals of v/vt/vn quads: those are compared without them
        uv = np.asarray(g["visual"].uv) if with_uv and g.get("visual") is not None else None
        vn = np.asarray(g["vertex_normals"]) if with_vn and "vertex_normals" in g else None
        kept_uv, kept_vn = kept_uv and uv is not None, kept_vn and vn is not None
        rows.append((np.asarray(g["vertices"], float), faces, uv, vn))
    rows = [_rows(p, f, uv if kept_uv else None, vn if kept_vn else None) for p, f, uv, vn in rows]
    return _sorted(np.concatenate(rows)), kept_uv, kept_vn


def _sorted(rows: np.ndarray) -> np.ndarray:
    return rows[np.lexsort(rows.reshape(len(rows), -1).T[::-1])]


def _fast_path_taken(path, data: bytes) -> bool:
    p = objmod._Parser(path, data)
    lines, text = p.block(3, raw=True)
    line_end = np.cumsum(p.ends[lines] - p.starts[lines] + 1) - 1
    return objmod._uniform_faces(text, line_end) is not None


@pytest.mark.parametrize("name", sorted(FEATURES))
def test_feature_file_same_on_both_paths_and_as_trimesh(tmp_path, name):
    text = FEATURES[name]
    path = tmp_path / "m.obj"
    path.write_text(text)
    ours = read_obj(path)
    other = tmp_path / "irregular.obj"
    other.write_text(_irregular(text))
    assert not _fast_path_taken(other, other.read_bytes())
    _same(ours, read_obj(other))
    assert len(ours.faces) >= 2
    # trimesh joins no continuations, chokes on comments after a face and on indented lines:
    # give it them done
    plain = re.sub(r"#[^\n]*", "", text.replace("\\\n", ""))
    plain = "\n".join(line.strip() for line in plain.splitlines()) + "\n"
    want, kept_uv, kept_vn = _trimesh_rows(plain, ours.uvs is not None, ours.normals is not None)
    if name != "v/vt/vn quads":
        assert kept_uv == (ours.uvs is not None) and kept_vn == (ours.normals is not None)
    got = _rows(ours.positions, ours.faces, ours.uvs if kept_uv else None,
                ours.normals if kept_vn else None)
    got = _sorted(got)
    np.testing.assert_allclose(got, want, atol=1e-5)


def _irregular_numbers(text: str) -> str:
    """``text`` with a doubled space in its first v, vt and vn lines: the general float path."""
    for word in ("v", "vt", "vn"):
        text = re.sub(rf"(?m)^{word} ", f"{word}  ", text, count=1)
    return text


@pytest.mark.parametrize("name", sorted(FEATURES))
def test_number_blocks_same_on_both_paths(tmp_path, name):
    text = FEATURES[name]
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    a.write_text(text)
    b.write_text(_irregular_numbers(text))
    assert a.read_bytes() != b.read_bytes()
    _same(read_obj(a), read_obj(b))


def test_mixed_forms_and_extra_numbers(tmp_path):
    """Corners of two forms, a w after x y z and a third vt number: the general paths, same mesh."""
    extra = GRID.replace("\n", " 1\n") + UVS.replace("\n", " 0\n") + NORMALS
    plain = GRID + UVS + NORMALS
    faces = "f 1/1/1 2//2 5/5/1\nf 1/1/1 5/5/2 4/4/1\n"  # one corner without vt: vt dropped
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    a.write_text(extra + faces)
    b.write_text(plain + faces.replace("2//2", "2/2/2"))
    ma, mb = read_obj(a), read_obj(b)
    assert ma.uvs is None and mb.uvs is not None
    np.testing.assert_array_equal(ma.faces, mb.faces)
    np.testing.assert_array_equal(ma.positions, mb.positions)
    np.testing.assert_array_equal(ma.normals, mb.normals)


def test_regular_files_take_the_fast_path(tmp_path):
    for name in ("triangles", "quads", "v/vt", "v//vn", "v/vt/vn quads", "groups, materials"):
        assert _fast_path_taken(tmp_path / "m.obj", FEATURES[name].encode()), name
    assert _fast_path_taken(tmp_path / "m.obj", FEATURES["pentagon + triangle"].encode())
    for name in ("v/vt and v//vn mixed", "comments, continuation, crlf, tabs"):
        assert not _fast_path_taken(tmp_path / "m.obj", FEATURES[name].encode()), name


def test_group_and_material_names_kept(tmp_path):
    path = tmp_path / "m.obj"
    path.write_text(FEATURES["groups, materials"])
    m = read_obj(path)
    assert m.mtllibs == ["a.mtl", "b.mtl"] and m.materials == ["red", "blue"]
    assert m.groups == ["left", "right"]
    assert set(m.face_material.tolist()) == {0, 1} and set(m.face_group.tolist()) == {0, 1}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_same_error_on_both_paths(tmp_path, name):
    text, fragment = MALFORMED[name]
    msgs = []
    for variant in (text, _irregular(text) if "\nf " in text else text):
        path = tmp_path / "m.obj"
        path.write_text(variant)
        with pytest.raises(InputError) as err:
            read_obj(path)
        msg = str(err.value)
        assert msg.startswith(f"{path}: ") and "\n" not in msg and fragment in msg, msg
        msgs.append(msg)
    assert msgs[0] == msgs[1]


def test_real_files_same_on_both_paths(data_dir, tmp_path):
    files = sorted((data_dir / "models").rglob("*.obj"))
    assert len(files) >= 10
    fast = 0
    for path in files:
        data = path.read_bytes()
        fast += _fast_path_taken(path, data)
        other = tmp_path / path.name
        text = data.decode("utf-8", "replace")
        ours = read_obj(path)
        other.write_bytes(_irregular(text).encode())
        _same(ours, read_obj(other))
        other.write_bytes(_irregular_numbers(text).encode())  # the general float path
        _same(ours, read_obj(other))
    assert fast >= 5  # most real files are regular
