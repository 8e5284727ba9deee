"""The OBJ reader's general path: any form of the grammar, held whole, every error worded.

Every index is checked: OBJ is 1-based, index 0 is invalid, index k > 0 must be <= the number
of v (vt, vn) lines in the file, and a negative index -k counts back from the vertices defined
before its face line (-1 is the last one), so it must satisfy k <= that count. A bad index, a
bad number, or a face with fewer than 3 corners is an InputError naming the line.

Parsing is numpy over whole blocks of same-kind lines (not a Python loop per line). Blocks
whose lines all have one shape (what exporters write) take a fast path checked on the text
without its numbers (one bytes.translate); any other block takes the per-token path, which
words every error (docs/loading.md; tests/test_readers_obj.py runs both on the same files).
read_obj reads here whatever the chunked path (stream.py) leaves to it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.geometry.obj.assemble import assemble
from texprep.geometry.obj.grammar import (
    LEAST_KEEP,
    NUMBER,
    WORDS,
    WS,
    ObjMesh,
    line_kinds,
    name_entry,
    names_per_triangle,
    regular_faces,
    token_starts,
    tokens,
)

_CONTINUATION = re.compile(rb"\\ *\n")


def parse(path: Path, data: bytes) -> ObjMesh:
    """The mesh of OBJ bytes ``data`` (any form of the grammar); InputError naming the line."""
    if b"\x00" in data:
        raise InputError("not a text OBJ file (it contains binary data)", path)
    return _Parser(path, data).run()


def read_all(path: Path, size: int | None) -> bytes:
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
            data = data.translate(WS)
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
        self.kind, self.c0 = line_kinds(buf, starts, bare=True)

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
        word = WORDS[k]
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
        _, pos = self.floats(0)
        _, vt = self.floats(1)
        _, vn = self.floats(2)
        if not len(pos):
            raise InputError("no vertices ('v' lines): not an OBJ mesh", self.path)
        return self.faces(pos, vt, vn)

    def floats(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The first ``keep`` numbers of each line of kind ``k`` (missing ones are 0)."""
        least, keep = LEAST_KEEP[k]
        lines, text = self.block(k)
        if not len(lines):
            return lines, np.zeros((0, keep))
        word = WORDS[k]
        # the usual block, the first line's count c of numbers on every line after one space
        # each (c > 3 for v: colours): its text without the numbers' characters is c spaces
        # (and the blanked keyword) a line, so no per-line counts are needed
        n, c = len(lines), len(text[: text.find(b"\n")].split())
        if c >= least and text.translate(None, NUMBER) == (b" " * (len(word) + c) + b"\n") * n:
            flat = tokens(text)
            if len(flat) == c * n:  # no empty token: each line has c
                if c == keep:
                    return lines, flat.reshape(-1, keep)
                out = np.zeros((n, keep))  # the first ``keep``; missing ones are 0
                out[:, : min(c, keep)] = flat.reshape(-1, c)[:, :keep]
                return lines, out
        counts = self.token_counts(text, len(lines))
        short = np.flatnonzero(counts < least)
        if len(short):
            raise self.fail(lines[short[0]], f"'{WORDS[k].decode()}' needs at least {least} numbers")
        flat = tokens(text)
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
        starts = token_starts(a)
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
        tok = token_starts(a)  # corner starts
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
        ints = tokens(text.replace(b"/", b" "), np.int64)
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


def _uniform_faces(text: bytes, nl: np.ndarray):
    """The general_faces tuple when the f lines (``text``, newlines at ``nl``) are regular
    (grammar.regular_faces); else None, and the general path words every error."""
    head = text[2 : nl[0]].split()  # text is the f lines as written, from 'f '
    held = [text]
    del text  # regular_faces frees it before the ints are parsed
    got = regular_faces(held, head, len(nl))
    if got is None:
        return None
    total = len(got.ints) // got.per
    corner_line = np.repeat(np.arange(len(nl)), got.k)
    per = np.full(total, got.per, np.int64)
    has_vt = np.full(total, got.n_slash >= 1 and not got.dbl)
    has_vn = np.full(total, got.n_slash == 2)
    return got.k, corner_line, got.ints, per, has_vt, has_vn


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


def _per_token(marks: np.ndarray, tok: np.ndarray) -> np.ndarray:
    """How many of the sorted offsets ``marks`` fall in each token [tok[i], tok[i + 1])."""
    return np.diff(np.searchsorted(marks, tok), append=len(marks))


