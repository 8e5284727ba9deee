"""The OBJ reader's chunked path (obj/stream.py) against its general path (obj/general.py).

Every feature, malformed and real file is read in chunks of many sizes (one line a chunk up to
the default), so chunk edges fall inside every block, at kind changes, inside names lines and
next to relative indices; the chunked path must give the general path's arrays bit for bit (or
give up on the file, and then read_obj's answer is the general path's), with chunks parsed in
this thread and in two worker threads, and leave no worker running however it ends. Its
fixed-decimal number reading is checked against np.fromstring bit for bit, -0.0 included.
"""

from __future__ import annotations

import itertools
import os
import re
import threading
import time

import numpy as np
import pytest
from test_readers_obj import FEATURES, FIELDS, GRID, MALFORMED, NORMALS, QUADS, UVS, _faces

from texprep.errors import InputError
from texprep.geometry.obj import general as objmod
from texprep.geometry.obj import read_obj
from texprep.geometry.obj import stream as obj_stream
from texprep.geometry.obj.stream import read_regular

CHUNKS = (1, 7, 40, 333, obj_stream.CHUNK)  # 1: every line its own chunk
THREADS = (1, 2)  # chunks parsed in this thread, and in two workers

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
    # vt / vn indices equal to the v ones are not kept apart until a run where they differ
    "vt the v index, then not": GRID + UVS + NORMALS + _faces(lambda i: f"{i}/{i}/{i % 2 + 1}")
    + "g b\n" + _faces(lambda i: f"{i}/{10 - i}/{i % 2 + 1}") + _faces(lambda i: f"{i}/{i}/1"),
    "vt the v index, then relative": GRID + UVS + _faces(lambda i: f"{i}/{i}", tris=True)
    + _faces(lambda i: f"{i - 10}/{i - 10}") + _faces(lambda i: f"{i}/{i}", tris=True),
    "vt the v index, then none": GRID + UVS + _faces(lambda i: f"{i}/{i}") + "o b\n"
    + _faces(str) + "o c\n" + _faces(lambda i: f"{i}/{i}"),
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
    # past int32: it would wrap to -1 (read as the last v, before this was checked)
    # vt dropped (an object has none), a later relative vt still checked
    "dropped relative vt before the first": ("o a\n" + GRID + UVS + _faces(lambda i: f"{i}/{i}")
                                              + "o b\n" + _faces(str) + "f 1/-10 2/2 5/5\n",
                                              "line 29: relative vt index -10 reaches before"),
    "relative index past int32": (GRID + "f -4294967297 -2 -1\n",
                                  "line 10: relative v index -4294967297 reaches before the first"),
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
        for threads in THREADS:
            got = read_regular(path, data, chunk=chunk, threads=threads)
            if name in REGULAR or name in EXTRA:
                assert got is not None, (name, chunk, threads)
            if got is not None:
                _bitwise_same(got, want)
            from_file = read_regular(path, None, len(data), chunk=chunk, threads=threads)
            assert (from_file is None) == (got is None)  # the file read in pieces
            if from_file is not None:
                _bitwise_same(from_file, want)


@pytest.mark.parametrize("name", sorted(GIVE_UP))
def test_irregular_files_left_to_the_general_path(tmp_path, name):
    path = tmp_path / "m.obj"
    path.write_bytes(GIVE_UP[name].encode())
    data = path.read_bytes()
    for chunk in CHUNKS:
        for threads in THREADS:
            assert read_regular(path, data, chunk=chunk, threads=threads) is None, chunk
    _bitwise_same(read_obj(path), _general(path, data))


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_never_read_by_the_chunked_path(tmp_path, name):
    text, fragment = MALFORMED[name]
    path = tmp_path / "m.obj"
    path.write_text(text)
    data = path.read_bytes()
    for chunk in CHUNKS:
        for threads in THREADS:
            assert read_regular(path, data, chunk=chunk, threads=threads) is None, chunk
    with pytest.raises(InputError) as err:  # the general path words the error
        read_obj(path, size=len(data))
    assert fragment in str(err.value)


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_errors_past_the_shape_checks_left_to_the_general_path(tmp_path, name):
    text, fragment = ERRORS[name]
    path = tmp_path / "m.obj"
    path.write_text(text)
    for chunk in CHUNKS:
        for threads in THREADS:
            assert read_regular(path, path.read_bytes(), chunk=chunk, threads=threads) is None
    with pytest.raises(InputError, match=fragment):
        read_obj(path)


def test_relative_indices_across_chunks(tmp_path):
    """Each f run counts back from the v lines above it, wherever the chunks end."""
    text = EXTRA["interleaved, relative"]
    path = tmp_path / "m.obj"
    path.write_text(text)
    for chunk, threads in itertools.product(CHUNKS, THREADS):
        m = read_regular(path, path.read_bytes(), chunk=chunk, threads=threads)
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
        for threads in THREADS:
            assert read_regular(path, path.read_bytes(), chunk=chunk, threads=threads) is None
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
        ["1.000", "2.0-0", "3.000"],  # a sign inside the decimals
        ["1.000", "2.+00", "3.000"],  # a sign right after the point
        ["1.000", "-.---", "3.000"],  # signs for decimals
        ["1.000000", "0.5", "-1.0"],  # fewer decimals, the next gap 6 bytes after the point
        ["1.000", "2.00", "3.0000"],  # one short, one long: the same digit count in all
    ],
)
def test_other_numbers_are_not_read_as_fixed_decimals(tokens):
    assert obj_stream._fixed_point(_block(tokens, 3), b"v", 1, 3) is None


def test_fixed_decimals_accepted_exactly_when_every_number_has_d_of_them():
    """Random blocks of valid and broken numbers: read as fixed decimals if and only if every
    number is [+-]digits.d digits (the first number's d), and then bit for bit as strtod."""
    rng = np.random.default_rng(11)
    pick = lambda options: options[rng.integers(len(options))]  # noqa: E731
    read = 0
    for _ in range(3000):
        d, n = int(rng.integers(1, 8)), int(rng.integers(1, 5))
        end = pick([" \n", "\n", "\n"])
        tokens = []
        for _ in range(3 * n):
            digits = d if rng.random() < 0.93 else int(rng.integers(0, d + 3))
            fraction = "".join(pick("0123456789" if rng.random() < 0.98 else "+-") for _ in range(digits))
            whole = "".join(pick("0123456789") for _ in range(int(rng.integers(0, 3))))
            tokens.append(pick(["", "", "-", "+", "--"]) + whole + "." + fraction)
        text = "".join("v " + " ".join(tokens[3 * i : 3 * i + 3]) + end for i in range(n)).encode()
        got = obj_stream._fixed_point(text, b"v", n, 3, end.encode())
        first = len(tokens[0]) - tokens[0].index(".") - 1
        valid = first > 0 and all(re.fullmatch(rf"[+-]?\d*\.\d{{{first}}}", t) for t in tokens)
        assert (got is not None) == valid, text
        if got is not None:
            read += 1
            want = np.fromstring(text.replace(b"v", b" "), sep=" ")
            assert got.view(np.int64).tolist() == want.view(np.int64).tolist(), text
    assert 200 < read < 2800  # both answers are well covered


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
        for threads in THREADS:
            _bitwise_same(read_regular(path, data, chunk=chunk, threads=threads), want)


def test_real_files_chunked_same_as_general(data_dir):
    files = sorted((data_dir / "models").rglob("*.obj"))
    assert len(files) >= 10
    taken = 0
    for path in files:
        data = path.read_bytes()
        want = _general(path, data)
        for chunk in (4096, obj_stream.CHUNK):
            for threads in THREADS:
                got = read_regular(path, None, len(data), chunk=chunk, threads=threads)
                if got is not None:
                    taken += chunk == obj_stream.CHUNK and threads == 1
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


def _workers() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith("texprep-obj")]


def test_default_thread_count_is_at_most_two():
    assert obj_stream.THREADS == min(2, os.cpu_count() or 1)


def test_chunks_parsed_in_two_threads_and_no_worker_left_running(tmp_path, monkeypatch):
    """With two threads, chunks are parsed by this thread and one worker (so the arrays above
    were made by both); however a read ends (read, given up in a worker, a size error in
    this thread with chunks queued), the worker has been joined when it returns."""
    names = set()
    parse = obj_stream._parse

    def recorded(text, first):
        names.add(threading.current_thread().name)
        time.sleep(0.001)  # each chunk takes a while: the next one is queued meanwhile
        return parse(text, first)

    monkeypatch.setattr(obj_stream, "_parse", recorded)
    assert not _workers()
    path = tmp_path / "m.obj"
    path.write_text(FIXED)
    size = path.stat().st_size
    want = _general(path, path.read_bytes())
    _bitwise_same(read_regular(path, None, size, chunk=7, threads=2), want)
    here = threading.current_thread().name
    assert here in names and len(names - {here}) == 1, names  # this thread and one worker
    assert all(n.startswith("texprep-obj") for n in names - {here})
    assert not _workers()
    names.clear()
    assert read_regular(path, None, size, chunk=7, threads=1).faces.shape == (8, 3)
    assert names == {threading.current_thread().name}  # one thread: this one, no pool
    # a chunk that is not regular, with later chunks queued: given up in a worker
    path.write_text(GRID + "f 1 2 5 # x\n" + _faces(str, tris=True) * 3)
    assert read_regular(path, None, path.stat().st_size, chunk=1, threads=2) is None
    assert not _workers()
    path.write_text(FIXED)
    for wrong in (size - 1, size + 1):  # shrank / grew: refused in this thread
        with pytest.raises(InputError, match="file changed size while it was read"):
            read_regular(path, None, wrong, chunk=7, threads=2)
        assert not _workers()
