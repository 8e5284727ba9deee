"""A strict, vectorised Wavefront OBJ reader (v, vt, vn, f; groups and material names).

Every index is checked: OBJ is 1-based, index 0 is invalid, index k > 0 must be <= the number
of v (vt, vn) lines in the file, and a negative index -k counts back from the vertices defined
before its face line (-1 is the last one), so it must satisfy k <= that count. A bad index, a
bad number, or a face with fewer than 3 corners is an InputError naming the line.

Parsing is numpy over whole blocks of same-kind lines (not a Python loop per line): the
corners of polygons are fan-triangulated, and a corner is one output vertex per distinct
(v, vt, vn) triple, so UV and normal seams stay split as trimesh splits them. Blocks whose
lines all have one shape (what exporters write) take a fast path checked on the text without
its numbers (one bytes.translate); any other block takes the general path, which words every
error (docs/loading.md; tests/test_readers_obj.py runs both on the same files). read_obj first
tries obj_stream.py, which reads a regular file in chunks without holding its text, with the
same checks and assemble(); this parser reads whatever that one leaves to it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.geometry.rows import unique

_WS = bytes.maketrans(b"\t\r\v\f", b"    ")  # all whitespace becomes one kind of space
_CONTINUATION = re.compile(rb"\\ *\n")
_KINDS = {b"v": 0, b"vt": 1, b"vn": 2, b"f": 3}
_NUMBER = b"0123456789.eE+-"  # the characters of a number as np.fromstring reads it


@dataclass(frozen=True)
class ObjMesh:
    """What read_obj found: triangles over split corners, plus the file's names."""

    positions: np.ndarray  # (N, 3) float64
    faces: np.ndarray  # (T, 3) int64, fan-triangulated
    uvs: np.ndarray | None  # (N, 2) when every corner has a vt
    normals: np.ndarray | None  # (N, 3) when every corner has a vn (as written, not unit)
    face_line: np.ndarray  # (T,) 1-based line of the f statement each triangle came from
    face_material: np.ndarray  # (T,) index into materials, -1 before any usemtl
    face_group: np.ndarray  # (T,) index into groups, -1 before any g / o
    materials: list[str] = field(default_factory=list)
    groups: list[str] = field(default_factory=list)
    mtllibs: list[str] = field(default_factory=list)


def read_obj(path: str | Path, data: bytes | None = None, *, size: int | None = None) -> ObjMesh:
    """Parse an OBJ file (or its bytes ``data``); raise InputError naming the bad line.
    ``size``: the file's size as checked (one that changes while it is read is refused)."""
    from texprep.geometry.obj_stream import read_regular

    path = Path(path)
    mesh = read_regular(path, data, size)  # a regular file, about 1 MB at a time
    if mesh is not None:
        return mesh
    if data is None:
        data = _read_all(path, size)
    if b"\x00" in data:
        raise InputError("not a text OBJ file (it contains binary data)", path)
    return _Parser(path, data).run()


def _read_all(path: Path, size: int | None) -> bytes:
    """The file's bytes, refused if its size is not the ``size`` its size check saw."""
    with open(path, "rb") as fh:
        data = fh.read() if size is None else fh.read(size + 1)
    if size is not None and len(data) != size:
        raise InputError("file changed size while it was read", path)
    return data


class _Parser:
    def __init__(self, path: Path, data: bytes) -> None:
        self.path = path
        if data.startswith(b"\xef\xbb\xbf"):  # a UTF-8 byte order mark would hide the first line
            data = data[3:]
        if any(c in data for c in (b"\t", b"\r", b"\v", b"\f")):
            data = data.translate(_WS)
        joins = np.zeros(0, np.int64)
        if b"\\" in data:  # a trailing backslash continues the statement on the next line
            starts = [m.start() for m in _CONTINUATION.finditer(data)]
            if starts:
                nl_before = np.array([data.count(b"\n", 0, s) for s in starts], np.int64)
                joins = nl_before - np.arange(len(starts))  # joined line, in new numbering
                data = _CONTINUATION.sub(b" ", data)
        data = _drop_comments(data)
        if not data.endswith(b"\n"):
            data += b"\n"
        buf = np.frombuffer(data, np.uint8)
        ends = np.flatnonzero(buf == 10)
        starts = np.concatenate([[0], ends[:-1] + 1])
        if (buf[starts] == 32).any() and _indented(data, starts, ends, buf):
            data = re.sub(rb"(?m)^ +", b"", data)  # rare: statements indented by spaces
            buf = np.frombuffer(data, np.uint8)
            ends = np.flatnonzero(buf == 10)
            starts = np.concatenate([[0], ends[:-1] + 1])
        self.data = data
        self.joins = joins
        self.starts = starts
        self.ends = ends
        last = len(buf) - 1  # the final newline: reading past a line's end sees a separator
        c0 = buf[starts]
        c1 = buf[np.minimum(starts + 1, last)]
        c2 = buf[np.minimum(starts + 2, last)]
        sep1 = (c1 == 32) | (c1 == 10)
        sep2 = (c2 == 32) | (c2 == 10)
        kind = np.full(len(starts), -1, np.int8)
        kind[(c0 == 118) & sep1] = 0  # v
        kind[(c0 == 118) & (c1 == 116) & sep2] = 1  # vt
        kind[(c0 == 118) & (c1 == 110) & sep2] = 2  # vn
        kind[(c0 == 102) & sep1] = 3  # f
        self.kind = kind
        self.c0 = c0

    def line_no(self, line: np.ndarray | int) -> np.ndarray | int:
        """1-based line number in the original file of (joined) line index ``line``."""
        return np.asarray(line) + 1 + np.searchsorted(self.joins, line, side="left")

    def fail(self, line: int, message: str) -> InputError:
        return InputError(f"line {int(self.line_no(line))}: {message}", self.path)

    def block(self, k: int, raw: bool = False) -> tuple[np.ndarray, bytes]:
        """(line indices, text) of every line of kind ``k``, its keyword blanked out (kept if
        ``raw``); every line keeps its length, so offsets match the file's."""
        lines = np.flatnonzero(self.kind == k)
        if not len(lines):
            return lines, b""
        word = (b"v", b"vt", b"vn", b"f")[k]
        # consecutive lines of one kind are one slice of the file: few slices, no per-line loop
        brk = np.flatnonzero(np.diff(lines) != 1) + 1
        run_a = np.concatenate([[0], brk])
        run_b = np.concatenate([brk, [len(lines)]]) - 1
        blank = b" " * len(word)
        table = bytes.maketrans(word, blank)
        pieces = []
        for a, b in zip(lines[run_a], lines[run_b], strict=True):
            s = self.data[self.starts[a] : self.ends[b] + 1]
            n = b - a + 1
            if raw:
                pieces.append(s)
                continue
            # one translate pass when the keyword's letters occur only as keywords (no 'v' or
            # 't' in a number, no 'f' in an index), else the exact keyword replace
            if all(s.count(c) == n for c in set(word)):
                pieces.append(s.translate(table))
            else:
                pieces.append(blank + s[len(word) :].replace(b"\n" + word, b"\n" + blank))
        return lines, pieces[0] if len(pieces) == 1 else b"".join(pieces)

    def run(self) -> ObjMesh:
        pos_lines, pos = self.floats(0, 3, 3)
        _, vt = self.floats(1, 1, 2)
        _, vn = self.floats(2, 3, 3)
        if not len(pos):
            raise InputError("no vertices ('v' lines): not an OBJ mesh", self.path)
        return self.faces(pos, vt, vn)

    def floats(self, k: int, least: int, keep: int) -> tuple[np.ndarray, np.ndarray]:
        """The first ``keep`` numbers of each line of kind ``k`` (missing ones are 0)."""
        lines, text = self.block(k)
        if not len(lines):
            return lines, np.zeros((0, keep))
        word = (b"v", b"vt", b"vn")[k]
        # the usual block, the first line's count c of numbers on every line after one space
        # each (c > 3 for v: colours): its text without the numbers' characters is c spaces
        # (and the blanked keyword) a line, so no per-line counts are needed
        n, c = len(lines), len(text[: text.find(b"\n")].split())
        if c >= least and text.translate(None, _NUMBER) == (b" " * (len(word) + c) + b"\n") * n:
            try:
                flat = np.fromstring(text, sep=" ")
            except ValueError:
                flat = np.zeros(0)
            if len(flat) == c * n:  # no empty token: each line has c
                if c == keep:
                    return lines, flat.reshape(-1, keep)
                out = np.zeros((n, keep))  # the first ``keep``; missing ones are 0
                out[:, : min(c, keep)] = flat.reshape(-1, c)[:, :keep]
                return lines, out
        counts = self.token_counts(text, len(lines))
        short = np.flatnonzero(counts < least)
        if len(short):
            word = ("v", "vt", "vn")[k]
            raise self.fail(lines[short[0]], f"'{word}' needs at least {least} numbers")
        try:
            flat = np.fromstring(text, sep=" ")
        except ValueError:
            flat = np.zeros(0)
        if len(flat) != counts.sum():
            self.bad_token(lines, float)
        if (counts == keep).all():
            return lines, flat.reshape(-1, keep)
        out = np.zeros((len(lines), keep))
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        for j in range(keep):
            has = counts > j
            out[has, j] = flat[first[has] + j]
        return lines, out

    def token_counts(self, text: bytes, n_lines: int) -> np.ndarray:
        """Whitespace-separated tokens on each line of ``text`` (lines end in a newline)."""
        a = np.frombuffer(text, np.uint8)
        starts = _token_starts(a)
        nl = np.flatnonzero(a == 10)
        return np.diff(np.searchsorted(starts, nl, side="right"), prepend=0)[:n_lines]

    def bad_token(self, lines: np.ndarray, conv: type) -> None:
        """Find and report the first token ``conv`` cannot read (the slow path, errors only)."""
        kind = "index" if conv is int else "number"
        for line in lines:
            for tok in self.data[self.starts[line] : self.ends[line]].split()[1:]:
                parts = tok.split(b"/") if conv is int else [tok]
                # legal corners: v, v/vt, v/vt/vn, v//vn
                empty_ok = len(parts) == 3 and parts[1] == b""
                for j, part in enumerate(parts):
                    try:
                        if not (part == b"" and j == 1 and empty_ok):
                            conv(part)
                    except ValueError:
                        shown = tok.decode("utf-8", "replace")
                        raise self.fail(line, f"bad {kind} '{shown}'") from None
        raise InputError(f"malformed {kind}s", self.path)  # pragma: no cover - found above

    def faces(self, pos: np.ndarray, vt: np.ndarray, vn: np.ndarray) -> ObjMesh:
        lines, text = self.block(3, raw=True)
        if not len(lines):
            raise InputError(f"no faces ('f' lines) among {len(pos)} vertices", self.path)
        line_end = np.cumsum(self.ends[lines] - self.starts[lines] + 1) - 1  # newlines in text
        held = [text]
        del text
        parsed = _uniform_faces(held.pop(), line_end)  # its only holder: freed before the ints
        if parsed is None:
            parsed = self.general_faces(self.block(3)[1], lines)
        k, corner_line, ints, per, has_vt, has_vn = parsed
        # one corner form (the fields are strided views) and / or one polygon size (a fixed fan)
        uniform = all(bool((a == a[0]).all()) for a in (per, has_vt, has_vn))
        table = first = None
        lo = hi = [None] * 3
        if uniform:  # every corner has the same fields: strided views, no gathers
            table = ints.reshape(-1, int(per[0]))
            lo, hi = table.min(axis=0), table.max(axis=0)  # one pass for every field's range
            col = [0, 1 if has_vt[0] else None, -1 if has_vn[0] else None]
            fields = [None if c is None else table[:, c] for c in col]
            lo, hi = ([None if c is None else b[c] for c in col] for b in (lo, hi))
        else:
            first = np.concatenate([[0], np.cumsum(per)[:-1]])
            fields = [ints[first], None, None]
        v_idx = self.resolve(fields[0], 0, corner_line, lines, len(pos), "v", (lo[0], hi[0]))
        # every vt / vn index is checked; they are used only if every corner has one
        vt_idx = vn_idx = None
        if uniform:
            if fields[1] is not None:
                vt_idx = self.resolve(fields[1], 1, corner_line, lines, len(vt), "vt", (lo[1], hi[1]))
            if fields[2] is not None:
                vn_idx = self.resolve(fields[2], 2, corner_line, lines, len(vn), "vn", (lo[2], hi[2]))
        else:
            if has_vt.any():
                sel = np.flatnonzero(has_vt)
                got = self.resolve(ints[first[sel] + 1], 1, corner_line[sel], lines, len(vt), "vt")
                vt_idx = got if len(sel) == len(corner_line) else None
            if has_vn.any():
                sel = np.flatnonzero(has_vn)
                got = self.resolve(ints[first[sel] + per[sel] - 1], 2, corner_line[sel], lines, len(vn), "vn")
                vn_idx = got if len(sel) == len(corner_line) else None
        # checked: free the parsed fields before the gathers
        del parsed, ints, per, corner_line, has_vt, has_vn, fields, table, first, lo, hi
        idx = [v_idx, vt_idx, vn_idx]
        del v_idx, vt_idx, vn_idx  # assemble empties idx: each is freed once used
        return assemble(pos, vt, vn, idx, k, lines, self.names, self.line_no)

    def general_faces(self, text: bytes, lines: np.ndarray):
        """(corners per line, line of each corner, ints, fields per corner, has vt, has vn)."""
        a = np.frombuffer(text, np.uint8)
        tok = _token_starts(a)  # corner starts
        nl = np.flatnonzero(a == 10)
        k = np.diff(np.searchsorted(tok, nl), prepend=0)  # corners on each f line
        corner_line = np.repeat(np.arange(len(lines)), k)  # which f line each corner is on
        few = np.flatnonzero(k < 3)
        if len(few):
            raise self.fail(lines[few[0]], f"a face needs at least 3 corners, this one has {k[few[0]]}")
        if b"/" in text:
            # slashes per corner: segment sums from each corner's start to the next one's
            sl = np.flatnonzero(a == 47)
            n_slash = _per_token(sl, tok)
            if b"//" in text:
                dbl = _per_token(sl[:-1][np.diff(sl) == 1], tok) > 0  # '//': vn without vt
            else:
                dbl = np.zeros(len(tok), bool)
        else:
            n_slash, dbl = np.zeros(len(tok), np.int32), np.zeros(len(tok), bool)
        if (n_slash > 2).any():
            c = int(np.flatnonzero(n_slash > 2)[0])
            raise self.fail(lines[corner_line[c]], "a corner has more than 3 fields (v/vt/vn)")
        has_vt = (n_slash >= 1) & ~dbl
        has_vn = n_slash == 2
        per = 1 + has_vt + has_vn
        try:
            ints = np.fromstring(text.replace(b"/", b" "), sep=" ", dtype=np.int64)
        except ValueError:
            ints = np.zeros(0, np.int64)
        if len(ints) != per.sum():
            self.bad_token(lines, int)
        return k, corner_line, ints, per, has_vt, has_vn

    def resolve(
        self,
        idx: np.ndarray,
        k: int,
        corner_line: np.ndarray,
        lines: np.ndarray,
        total: int,
        word: str,
        bounds: tuple = (None, None),
    ) -> np.ndarray:
        """1-based / negative OBJ indices -> 0-based, checked (InputError naming the line);
        ``bounds`` is (min, max) of ``idx`` when the caller has it."""
        if len(idx):
            lo, hi = (idx.min(), idx.max()) if bounds[0] is None else bounds
            if 0 < lo and hi <= total:  # the usual case
                return idx - 1
        before = None
        if (idx < 0).any():  # relative: -1 is the last one defined above the face's line
            before = np.cumsum(self.kind == k)[lines][corner_line]
            out = np.where(idx < 0, before + idx, idx - 1)
        else:
            out = idx - 1
        bad = (idx == 0) | (out < 0) | (out >= total)
        if bad.any():
            c = int(np.flatnonzero(bad)[0])
            i, line = int(idx[c]), lines[corner_line[c]]
            if i == 0:
                msg = f"{word} index 0 is invalid (OBJ indices start at 1)"
            elif i < 0:
                msg = (f"relative {word} index {i} reaches before the first one "
                       f"({int(before[c])} defined above this line)")  # type: ignore[index]
            else:
                msg = f"{word} index {i} is past the last one (the file has {total})"
            raise self.fail(line, msg)
        return out

    def names(self, tri_line: np.ndarray):
        """Material and group per triangle from usemtl / g / o lines, and the mtllib names."""
        # only lines starting like usemtl, g, o, mtllib: blank and comment lines are skipped
        other = np.flatnonzero((self.kind < 0) & np.isin(self.c0, list(b"ugom")))
        entries = []
        for line in other:
            entry = name_entry(self.data[self.starts[line] : self.ends[line]])
            if entry is not None:
                entries.append((line, *entry))
        return names_per_triangle(entries, tri_line)


def name_entry(line: bytes) -> tuple[bytes, str] | None:
    """(keyword, name) of a usemtl / g / o / mtllib line (comment removed), else None."""
    words = line.split(maxsplit=1)
    if not words or words[0] not in (b"usemtl", b"g", b"o", b"mtllib"):
        return None
    return words[0], words[1].strip().decode("utf-8", "replace") if len(words) > 1 else ""


def names_per_triangle(entries: list, tri_line: np.ndarray):
    """(materials, material per triangle, groups, group per triangle, mtllibs) from the
    (line, keyword, name) entries in file order."""
    mats: dict[str, int] = {}  # name -> id, in order of first use (a list search was O(n^2))
    groups: dict[str, int] = {}
    libs: list[str] = []
    mat_at, mat_id, grp_at, grp_id = [], [], [], []
    for line, word, name in entries:
        if word == b"mtllib":
            libs.extend(name.split())
            continue
        table, at, ids = (mats, mat_at, mat_id) if word == b"usemtl" else (groups, grp_at, grp_id)
        at.append(line)
        ids.append(table.setdefault(name, len(table)))
    return (list(mats), _state(tri_line, mat_at, mat_id), list(groups),
            _state(tri_line, grp_at, grp_id), libs)


def assemble(pos, vt, vn, idx, k, lines, names, line_no) -> ObjMesh:
    """The ObjMesh of checked 0-based corner indices ``idx`` = [v, vt or None, vn or None]
    (emptied here, so each is freed once used): ``k`` corners on each f line (``lines``: their
    line indices, or a function making them), fan-triangulated; ``names`` and ``line_no`` map
    each triangle's line to its names and its 1-based file line."""
    v_idx, vt_idx, vn_idx = idx
    idx.clear()
    n_tri = k - 2
    if bool((k == k[0]).all()):
        kk = int(k[0])
        face_of = np.repeat(np.arange(len(k)), kk - 2) if kk > 3 else None  # None: triangles
        fan = np.array([[0, i, i + 1] for i in range(1, kk - 1)])  # (kk - 2, 3)
        tri_corners = None  # triangles only: corners 3t, 3t + 1, 3t + 2 (no gather)
        if kk > 3:
            tri_corners = ((np.arange(len(k)) * kk)[:, None, None] + fan).reshape(-1, 3)
    else:
        face_of = np.repeat(np.arange(len(k)), n_tri)
        corner0 = np.concatenate([[0], np.cumsum(k)[:-1]])
        step = np.arange(len(face_of)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
        c0 = corner0[face_of]
        tri_corners = np.stack([c0, c0 + step, c0 + step + 1], axis=1)
    if vt_idx is None and vn_idx is None:
        # unreferenced v lines are dropped (as trimesh does), the rest keep their order
        used = np.zeros(len(pos), bool)
        used[v_idx] = True
        positions, uvs, normals = (pos if used.all() else pos[used]), None, None
        tris = (np.cumsum(used) - 1)[_corners(v_idx, tri_corners)]
    else:
        has_uv, has_normal = vt_idx is not None, vn_idx is not None
        idx = [v_idx, vt_idx, vn_idx]
        del v_idx, vt_idx, vn_idx  # _distinct_corners frees each once it is done with it
        corner_vertex, inverse = _distinct_corners(idx, len(pos))
        positions = _take(pos, corner_vertex[:, 0])
        uvs = _take(vt, corner_vertex[:, 1]) if has_uv else None
        normals = _take(vn, corner_vertex[:, 2]) if has_normal else None
        del corner_vertex
        tris = _corners(inverse, tri_corners)
    lines = lines() if callable(lines) else lines  # made only now: not held with the corners
    tri_line = lines if face_of is None else lines[face_of]
    mats, face_mat, groups, face_group, libs = names(tri_line)
    return ObjMesh(
        positions=positions,
        faces=tris,
        uvs=uvs,
        normals=normals,
        face_line=line_no(tri_line),
        face_material=face_mat,
        face_group=face_group,
        materials=mats,
        groups=groups,
        mtllibs=libs,
    )


def _take(values: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``values[rows]``; ``values`` itself (no copy) when ``rows`` is 0, 1, ..., len - 1."""
    if len(rows) == len(values) and np.array_equal(rows, np.arange(len(values))):
        return values
    return values[rows]


_F_SLASH_TO_SPACE = bytes.maketrans(b"f/", b"  ")


_DIGITS = b"0123456789-"


def corner_form(head: list[bytes]) -> tuple[int, bool, bytes] | None:
    """(slashes, whether '//', what is left of a corner without its digits: its space and
    slashes) of an f line's first corner ``head[0]``; None for fewer than 3 corners or more
    than 2 slashes (the general path's cases). Shared by both fast paths."""
    if len(head) < 3:
        return None
    n_slash, dbl = head[0].count(b"/"), b"//" in head[0]
    if n_slash > 2:
        return None
    return n_slash, dbl, b" " + b"/" * n_slash


def polygon_sizes(left: bytes, shape: bytes, corners: int, n: int, end: bytes = b"\n") -> np.ndarray | None:
    """Corners on each of ``n`` f lines given as ``left`` (their text without digits and signs):
    every line must be ``f``, whole corner ``shape``s (at least 3) and ``end``; else None.
    ``corners``: the first line's count (one comparison when every line has it)."""
    if left == (b"f" + shape * corners + end) * n:
        return np.broadcast_to(np.int64(corners), (n,))  # one size: no per-line array
    if left.replace(shape, b"") not in ((b"f" + end) * n, b"f\n" * n):  # a ' ' end goes with ' ' shapes
        return None
    ends = np.flatnonzero(np.frombuffer(left, np.uint8) == 10)
    k = (np.diff(ends, prepend=-1) - 1 - len(end)) // len(shape)  # line = 'f' + k shapes + end
    return None if (k < 3).any() else k


def _uniform_faces(text: bytes, nl: np.ndarray):
    """The general_faces tuple when every f line is ``f c c ...`` (at least 3 corners), every
    corner of the first one's form (v, v/vt, v//vn, v/vt/vn), single spaces; else None.

    Checked on the text without its digits and minus signs: each line must be ``f`` and its
    corners' shapes (``f // // //``): the first line's on every line (one comparison), else
    any number of them (polygons of mixed sizes, counted from the line lengths). With as many
    ints as such lines hold, every field has one. A file that is not that regular takes the
    general path, which words every error; both parse the same tokens with one np.fromstring.
    """
    n = len(nl)
    head = text[2 : nl[0]].split()  # text is the f lines as written, from 'f '
    form = corner_form(head)
    if form is None:
        return None
    n_slash, dbl, shape = form
    k = polygon_sizes(text.translate(None, _DIGITS), shape, len(head), n)
    if k is None:
        return None
    total = int(k.sum())
    # 'a/b/c' has at most 3 fields; '//' in every corner rules out 'a/b/c' among 'a//c' ones
    if dbl and text.count(b"//") != total:
        return None
    per_corner = 1 + n_slash - dbl
    spaced = text.translate(_F_SLASH_TO_SPACE)
    del text  # 70 MB for the 1.1M bunny: not held while the ints are parsed
    try:
        ints = np.fromstring(spaced, sep=" ", dtype=np.int64)
    except ValueError:
        return None
    del spaced
    if len(ints) != total * per_corner:  # a corner short of a field: an empty one
        return None
    corner_line = np.repeat(np.arange(n), k)
    per = np.full(total, per_corner, np.int64)
    has_vt = np.full(total, n_slash >= 1 and not dbl)
    has_vn = np.full(total, n_slash == 2)
    return k, corner_line, ints, per, has_vt, has_vn


_FEW = 20_000  # more comments / indented lines than this: one regex pass over the file instead


def _drop_comments(data: bytes) -> bytes:
    """``data`` with every ``#`` comment blanked to spaces (offsets and lines unchanged)."""
    pos = data.find(b"#")
    if pos < 0:
        return data
    spans = []
    while pos >= 0:
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        if pos and data[pos - 1] != 10:  # a whole-line comment is simply a line of no kind
            spans.append((pos, end))
            if len(spans) > _FEW:
                return re.sub(rb"#[^\n]*", lambda m: b" " * len(m.group()), data)
        pos = data.find(b"#", end)
    if not spans:
        return data
    out = bytearray(data)
    for a, b in spans:
        out[a:b] = b" " * (b - a)
    return bytes(out)


def _indented(data: bytes, starts: np.ndarray, ends: np.ndarray, buf: np.ndarray) -> bool:
    """Whether a line that starts with a space holds a statement (not only blanks)."""
    lines = np.flatnonzero(buf[starts] == 32)
    if len(lines) > _FEW:
        return True
    return any(data[starts[i] : ends[i]].strip() for i in lines)


def _corners(per_corner: np.ndarray, tri_corners: np.ndarray | None) -> np.ndarray:
    """(T, 3) values of each triangle's corners; None: the corners are already in triangles."""
    if tri_corners is not None:
        return per_corner[tri_corners]
    if per_corner.base is None and per_corner.flags.c_contiguous:
        per_corner.shape = (-1, 3)  # in place: an array of its own, which Mesh need not copy
        return per_corner
    return per_corner.reshape(-1, 3)


def _per_token(marks: np.ndarray, tok: np.ndarray) -> np.ndarray:
    """How many of the sorted offsets ``marks`` fall in each token [tok[i], tok[i + 1])."""
    return np.diff(np.searchsorted(marks, tok), append=len(marks))


def _token_starts(a: np.ndarray) -> np.ndarray:
    """Offsets where a token starts in ``a`` (bytes <= 32 separate tokens)."""
    solid = a > 32
    starts = np.flatnonzero(solid[1:] & ~solid[:-1]) + 1
    return np.concatenate([[0], starts]) if len(a) and solid[0] else starts


def _state(tri_line: np.ndarray, at: list[int], ids: list[int]) -> np.ndarray:
    """For each triangle, the id set by the last statement above its line (-1 if none)."""
    if not at or at[-1] < tri_line[0]:  # the usual case: one state above every face, or none
        # one value for all: a read-only broadcast view (no per-triangle memory)
        return np.broadcast_to(np.int64(ids[-1] if at else -1), (len(tri_line),))
    j = np.searchsorted(np.asarray(at), tri_line, side="right") - 1
    return np.where(j >= 0, np.asarray(ids, np.int64)[np.maximum(j, 0)], -1)


def _distinct_corners(idx: list, n_pos: int) -> tuple[np.ndarray, np.ndarray]:
    """(distinct (v, vt, vn) rows sorted by v, inverse) of the columns ``idx`` = [v, vt or
    None, vn or None], emptied as they are used; no sort when each v has one vt / vn."""
    v = idx[0]
    used = np.zeros(n_pos, bool)
    used[v] = True
    seen = []
    for a in idx[1:]:
        if a is None:
            seen.append(np.zeros(n_pos, np.int64))
            continue
        if a is v or np.array_equal(a, v):  # 'f 1/1/1 ...': the same index, one value per v
            seen.append(np.arange(n_pos))
            continue
        first = np.zeros(n_pos, np.int64)
        first[v] = a  # the last write wins; if any corner disagrees, v has two values
        if not (first[v] == a).all():
            key = np.stack([v, *(np.zeros_like(v) if c is None else c for c in idx[1:])], axis=1)
            idx.clear()
            del v, a, first, seen
            return _unique_rows(key)
        seen.append(first)
    idx.clear()  # no seams: one output vertex per used v, in v order
    a = None  # the last column: freed before the inverse is made
    keep = np.flatnonzero(used)
    every = bool(used.all())
    remap = None if every else np.cumsum(used) - 1
    del used
    rows = np.column_stack([keep, seen[0][keep], seen[1][keep]])
    return rows, v.astype(np.int64) if every else remap[v]  # every v used: v is the inverse


def _unique_rows(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct rows, inverse) of a non-negative int (C, 3) array, fast for big meshes."""
    key = key.astype(np.int64, copy=False)  # int32 columns: the packed key needs 64 bits
    span = key.max(axis=0) + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0**62:
        flat = (key[:, 0] * span[1] + key[:, 1]) * span[2] + key[:, 2]
        del key
        uniq, _, inverse = unique(flat, consume=True)
        rows = np.stack([uniq // (span[1] * span[2]), uniq // span[2] % span[1], uniq % span[2]], 1)
        return rows, inverse
    rows, inverse = np.unique(key, axis=0, return_inverse=True)
    return rows, inverse.reshape(-1)
