"""The OBJ reader's chunked path (obj_stream.py) against its general path (obj.py).

Every feature, malformed and real file is read in chunks of many sizes (one line a chunk up to
the default), so chunk edges fall inside every block, at kind changes, inside names lines and
next to relative indices; the chunked path must give the general path's arrays bit for bit (or
give up on the file, and then read_obj's answer is the general path's). Its fixed-decimal number
reading is checked against np.fromstring bit for bit, -0.0 included.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_readers_obj import FEATURES, FIELDS, GRID, MALFORMED, NORMALS, QUADS, UVS, _faces

from texprep.errors import InputError
from texprep.geometry import obj as objmod
from texprep.geometry import obj_stream
from texprep.geometry.obj import read_obj
from texprep.geometry.obj_stream import read_regular

CHUNKS = (1, 7, 40, 333, obj_stream.CHUNK)  # 1: every line its own chunk

# what exporters write: fixed decimals (%.6f), -0.000000, one corner form
FIXED = (
    "# exported\nmtllib m.mtl\no thing\n"
    + "".join(f"v {x:.6f} {-y:.6f} {0.1 * x * y - 0.2:.6f}\n" for y in range(3) for x in range(3))
    + "".join(f"vt {x / 2:.6f} {y / 3:.6f}\n" for y in range(3) for x in range(3))
    + "vn -0.000000 0.000000 1.000000\nvn 0.000000 -0.600000 0.800000\n"
    + "usemtl a\n" + _faces(lambda i: f"{i}/{i}/{1 + i % 2}", tris=True)
)

REGULAR = {
    "triangles", "quads", "v/vt", "v//vn", "v/vt/vn quads", "seams", "negative",
    "pentagon + triangle", "triangles, quads, a hexagon with vt", "groups, materials",
    "vertex colours, vt with w",
}

EXTRA = {
    "fixed decimals": FIXED,
    # v and f interleaved, each f run indexing back into the v run above it
    "interleaved, relative": "".join(
        f"v {i} 0 0\nv {i} 1 0\nv {i + 1} 0 0\nf -3 -2 -1\n" + (f"g g{i}\n" if i % 2 else "")
        for i in range(12)
    ),
    "v after f, positive indices": "f 1 2 3\nf 2 3 4\n" + GRID,
    "names between runs": "mtllib a.mtl\n" + GRID + UVS + "g one\nusemtl red\n"
    + _faces(lambda i: f"{i}/{i}", QUADS[:2], tris=True) + "s off\nusemtl blue\ng two\n"
    + _faces(lambda i: f"{i}/{i}", QUADS[2:], tris=True),
    "blank lines and comments": "\n\n# a\n" + GRID.replace("\n", "\n\n", 3) + "#\n"
    + _faces(str, tris=True).replace("\n", "\n# c\n", 2),
    "no final newline": GRID + _faces(str, tris=True).rstrip("\n"),
    # some exporters (Graphite: max-planck.obj) end every line with a space
    "trailing spaces": (GRID + _faces(str, tris=True)).replace("\n", " \n"),
    "trailing spaces, mixed polygons": (GRID + "f 1 2 3 6 5\nf 4 5 8\nf 5 6 9 8\n").replace(
        "\n", " \n"
    ),
    "trailing spaces, fixed decimals": FIXED.replace("\n", " \n"),
    "smoothing groups between faces": GRID + _faces(str, tris=True).replace("\n", "\ns 1\n"),
    "ignored statements": GRID + "vp 0.5 0.5\nl 1 2\nv1 2 3\nfo 1\np 3\n" + _faces(str),
    # objects of other corner forms (Blender: one without UVs): vt dropped, as the general path
    "corner forms by object": "o a\n" + GRID + UVS + NORMALS + _faces(lambda i: f"{i}/{i}/1")
    + "o b\n" + GRID + _faces(lambda i: f"{i + 9}//2") + "o c\n" + _faces(lambda i: f"{i}/9/1"),
    "crlf": (GRID + "g a\nusemtl b\n" + _faces(str, tris=True)).replace("\n", "\r\n"),
    "crlf, trailing spaces": FIXED.replace("\n", " \r\n"),
    "tabs, form feeds": (GRID + "usemtl\ta b\n" + _faces(str, tris=True)).replace("v ", "v\t")
    .replace("f 1 ", "f\f1\v"),
    "tab in an s line, a lone CR": GRID + "s\t1\n# a\rb\n" + _faces(str, tris=True),
}

GIVE_UP = {
    "continuation": GRID + "f 1 2 \\\n 5\n" + _faces(str, tris=True),
    "comment after a face": GRID + "f 1 2 5 # x\n" + _faces(str, tris=True),
    "two tabs in a row": GRID + "f\t\t1 2 5\n",
    "a CR before a space": GRID + "f 1 2 5\r \nf 2 3 6\n",
    "indented": GRID + "  f 1 2 5\n",
    "byte order mark": "\ufeff" + GRID + _faces(str, tris=True),
    "doubled space": GRID + "f 1  2 5\n",
}

# regular in small chunks only (each a run of its own): read or left alone, never different
EITHER = {
    "trailing space on some lines": GRID.replace("\n", " \n", 4) + _faces(str, tris=True),
    "two corner forms in a run": GRID + UVS + "f 1/1 2/2 5/5\nf 1 2 5\n",
}

# errors the chunked path must leave to the general path, which words them: a short line that a
# longer one would balance in the count, were the trailing space not proved to end every line;
# an index among corners whose vt are dropped
ERRORS = {
    "faces": (GRID + "f 1 2 3 \nf 1 2 3 4\nf 1 2  \n", "a face needs at least 3 corners"),
    "numbers": ("v 1 2 3 \nv 1 2 3 4\nv 1 2  \n" + GRID + "f 1 2 3\n",
                "'v' needs at least 3 numbers"),
    # a vt index that is dropped (not every corner has one) is still checked
    "dropped vt past the end": ("o a\n" + GRID + UVS + "f 1/99 2/2 5/5\no b\nf 1 2 5\n",
                                "line 20: vt index 99 is past the last one"),
}


def _general(path, data: bytes):
    return objmod._Parser(path, data).run()


def _bitwise_same(a, b):
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert x.tobytes() == y.tobytes(), name  # -0.0 and 0.0 differ here
    assert (a.materials, a.groups, a.mtllibs) == (b.materials, b.groups, b.mtllibs)


@pytest.mark.parametrize("name", sorted(FEATURES) + sorted(EXTRA) + sorted(EITHER))
def test_chunked_same_as_general_at_every_chunk_size(tmp_path, name):
    text = {**FEATURES, **EXTRA, **EITHER}[name]
    path = tmp_path / "m.obj"
    path.write_text(text)
    data = path.read_bytes()
    want = _general(path, data)
    for chunk in CHUNKS:
        got = read_regular(path, data, chunk=chunk)
        if name in REGULAR or name in EXTRA:
            assert got is not None, (name, chunk)
        if got is not None:
            _bitwise_same(got, want)
        from_file = read_regular(path, None, len(data), chunk=chunk)  # the file read in pieces
        assert (from_file is None) == (got is None)
        if from_file is not None:
            _bitwise_same(from_file, want)


@pytest.mark.parametrize("name", sorted(GIVE_UP))
def test_irregular_files_left_to_the_general_path(tmp_path, name):
    path = tmp_path / "m.obj"
    path.write_bytes(GIVE_UP[name].encode())
    data = path.read_bytes()
    for chunk in CHUNKS:
        assert read_regular(path, data, chunk=chunk) is None, chunk
    _bitwise_same(read_obj(path), _general(path, data))


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_never_read_by_the_chunked_path(tmp_path, name):
    text, fragment = MALFORMED[name]
    path = tmp_path / "m.obj"
    path.write_text(text)
    data = path.read_bytes()
    for chunk in CHUNKS:
        assert read_regular(path, data, chunk=chunk) is None, chunk
    with pytest.raises(InputError) as err:  # the general path words the error
        read_obj(path, size=len(data))
    assert fragment in str(err.value)


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_errors_past_the_shape_checks_left_to_the_general_path(tmp_path, name):
    text, fragment = ERRORS[name]
    path = tmp_path / "m.obj"
    path.write_text(text)
    for chunk in CHUNKS:
        assert read_regular(path, path.read_bytes(), chunk=chunk) is None, chunk
    with pytest.raises(InputError, match=fragment):
        read_obj(path)


def test_relative_indices_across_chunks(tmp_path):
    """Each f run counts back from the v lines above it, wherever the chunks end."""
    text = EXTRA["interleaved, relative"]
    path = tmp_path / "m.obj"
    path.write_text(text)
    for chunk in CHUNKS:
        m = read_regular(path, path.read_bytes(), chunk=chunk)
        # triangle i is (i, 0, 0), (i, 1, 0), (i + 1, 0, 0): its own three v lines
        tri = m.positions[m.faces]
        np.testing.assert_array_equal(tri[:, :, 0], np.arange(12)[:, None] + [0, 0, 1])
        np.testing.assert_array_equal(tri[:, :, 1], np.tile([0, 1, 0], (12, 1)))
        assert m.face_line.tolist() == [4 + 4 * i + i // 2 for i in range(12)]
        assert m.groups == [f"g{i}" for i in range(1, 12, 2)]
        assert m.face_group.tolist() == [-1, -1] + [g for g in range(5) for _ in (0, 1)]


def test_relative_index_reaching_before_the_first_is_an_error(tmp_path):
    path = tmp_path / "m.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n")
    for chunk in CHUNKS:
        assert read_regular(path, path.read_bytes(), chunk=chunk) is None
    with pytest.raises(InputError, match="line 3: relative v index -3 reaches before the first"):
        read_obj(path)


def test_file_that_changes_size_is_refused(tmp_path):
    path = tmp_path / "m.obj"
    path.write_text(FIXED)
    size = path.stat().st_size
    for wrong in (size - 1, size + 1):
        with pytest.raises(InputError, match="file changed size while it was read"):
            read_obj(path, size=wrong)
    assert read_obj(path, size=size).faces.shape == (8, 3)


def _block(tokens: list[str], per_line: int) -> bytes:
    lines = [" ".join(tokens[i : i + per_line]) for i in range(0, len(tokens), per_line)]
    return "".join(f"v {line}\n" for line in lines).encode()


@pytest.mark.parametrize("d", [1, 2, 4, 6, 9, 15])
def test_fixed_decimals_read_bit_for_bit_as_strtod(d):
    rng = np.random.default_rng(d)
    if d < 10:
        values = rng.standard_normal(3000) * 10.0 ** rng.integers(-3, 4, 3000)
    else:  # 15 decimals: one digit before the point stays below 2**53
        values = rng.uniform(-1, 1, 3000)
    tokens = [f"{x:.{d}f}" for x in values] + [f"-{0:.{d}f}", f"{0:.{d}f}", f"+{1.5:.{d}f}"] * 2
    tokens += ["-." + "0" * d, "-00." + "0" * d, "." + "5" * d, "-." + "5" * d]  # odd but valid
    tokens = tokens[: len(tokens) // 3 * 3]
    text = _block(tokens, 3)
    got = obj_stream._fixed_point(text, b"v", len(tokens) // 3, 3)
    assert got is not None
    want = np.fromstring(text.replace(b"v", b" "), sep=" ")
    assert got.view(np.int64).tolist() == want.view(np.int64).tolist()  # the same bits
    assert (np.signbit(got) & (got == 0)).sum() >= 2  # the -0.0 kept


@pytest.mark.parametrize(
    "tokens",
    [
        ["1.5", "2.25", "3.0"],  # decimals differ
        ["1e3", "2.000", "3.000"],  # exponent
        ["12345678901234567.0", "1.0", "1.0"],  # past 2**53
        ["1.2.3", "5", "1.0"],  # two points in one number, none in another
        ["1.000", "2", "3.000"],  # no point
        ["1-2.000", "1.000", "1.000"],  # a sign inside
        ["1.00-", "1.000", "1.000"],  # a sign among the decimals
    ],
)
def test_other_numbers_are_not_read_as_fixed_decimals(tokens):
    assert obj_stream._fixed_point(_block(tokens, 3), b"v", 1, 3) is None


def test_fixed_decimal_blocks_through_the_reader_match_the_general_path(tmp_path):
    rng = np.random.default_rng(7)
    pos = rng.standard_normal((500, 3))
    pos[::7] = 0.0
    pos[::11, 1] = -0.0
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in pos]
    lines += [f"vn {-x:.4f} {y:.4f} {z:.4f}\n" for x, y, z in pos]
    tri = rng.integers(1, 501, (900, 3))
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}\n" for a, b, c in tri]
    path = tmp_path / "m.obj"
    path.write_text("".join(lines))
    data = path.read_bytes()
    want = _general(path, data)
    assert (np.signbit(want.positions) & (want.positions == 0)).any()
    for chunk in (64, 4096, obj_stream.CHUNK):
        _bitwise_same(read_regular(path, data, chunk=chunk), want)


def test_real_files_chunked_same_as_general(data_dir):
    files = sorted((data_dir / "models").rglob("*.obj"))
    assert len(files) >= 10
    taken = 0
    for path in files:
        data = path.read_bytes()
        want = _general(path, data)
        for chunk in (4096, obj_stream.CHUNK):
            got = read_regular(path, None, len(data), chunk=chunk)
            if got is not None:
                taken += chunk == obj_stream.CHUNK
                _bitwise_same(got, want)
    assert taken >= 5  # most real files are regular


def test_growing_array_keeps_every_run_past_its_first_estimate():
    g = obj_stream._Growing(np.int32)
    runs = [np.arange(a, a + n, dtype=np.int32) for a, n in ((0, 5), (5, 17), (22, 300), (322, 3))]
    for run in runs:
        g.extend(len(run), 1.0)[:] = run  # scale 1: the first size is the first run's alone
    got = g.done()
    np.testing.assert_array_equal(got, np.arange(325))
    assert got.base is None and got.flags.owndata  # its own array: the loader seals, not copies
    rows = obj_stream._Growing(np.float64)
    rows.extend(6, 1.0)[:] = np.arange(6.0)
    rows.extend(3, 1.0)[:] = [6.0, 7.0, 8.0]
    out = rows.done(3)
    assert out.shape == (3, 3) and out.base is None and out[2].tolist() == [6.0, 7.0, 8.0]


def test_many_small_objects_left_to_the_general_path(tmp_path):
    """Past _MANY_RUNS kind changes in a chunk, the general path (whole blocks) reads it."""
    objects = obj_stream._MANY_RUNS // 2 + 2  # two kind changes each
    text = "".join(
        f"o part{i % 5}\nv {i} 0 0\nv {i} 1 0\nv {i + 1} 0 0\nf -3 -2 -1\n" for i in range(objects)
    )
    path = tmp_path / "m.obj"
    path.write_text(text)
    data = path.read_bytes()
    assert read_regular(path, data) is None
    assert read_regular(path, data, chunk=len(data) // 8) is not None  # fewer runs a chunk
    m = read_obj(path)
    _bitwise_same(m, _general(path, data))
    assert m.groups == [f"part{i}" for i in range(5)]  # in order of first use
    assert m.face_group.tolist() == [i % 5 for i in range(objects)]
