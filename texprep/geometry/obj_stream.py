"""The OBJ reader's chunked path: a regular file read about 1 MB at a time, never held whole.

Regular: runs of ``v`` / ``vt`` / ``vn`` / ``f`` lines each of one shape (single spaces, no
comment after a statement; the corners of an f run of one form, any polygon sizes), with blank,
comment, ``usemtl`` / ``g`` / ``o`` / ``mtllib`` and other lines between the runs; CRLF line
ends are read as LF and tabs as spaces (as the general path does), and a run's lines may all
end in one space. A chunk that is one run is proved so by its shape check alone (the text
without its numbers' characters is the keyword and one space per number on every line); only
a chunk where the kind changes has its lines classified. Anything else (a backslash, an
indented statement, a line of another shape, an index out of range) returns None and read_obj
reads the file with the general path (obj.py), which words every error: both give the same
arrays (tests/test_readers_obj*.py).

Numbers of one fixed decimal count (``%.6f``: what exporters write) are read as ints with the
point deleted and divided by 10**d: an int below 2**53 and 10**d are exact doubles, so the one
correctly rounded division is the double nearest the decimal, as strtod gives it; ``-0.000000``
keeps its sign. Other numbers go through np.fromstring. Indices are kept as int32 columns.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.geometry.obj import ObjMesh, assemble, name_entry, names_per_triangle, polygon_sizes

CHUNK = 1 << 20  # bytes read at a time: bounds the text held; 1-2 MB measured fastest (cache)
_NUMBER = b"0123456789.eE+-"  # the characters of a number as np.fromstring reads it
_DIGITS = b"0123456789-"  # the characters of an index
_KEYWORDS_TO_SPACE = bytes.maketrans(b"vtn", b"   ")  # safe once the shape check passed
_F_SLASH_TO_SPACE = bytes.maketrans(b"f/", b"  ")
_FRACTION_CHECK = bytes.maketrans(b"123456789\n", b"000000000 ")  # digits 0, newline a gap
_WORDS = (b"v ", b"vt ", b"vn ", b"f ")
_LEAST_KEEP = ((3, 3), (1, 2), (3, 3))  # numbers a v / vt / vn line needs, and keeps
_WS = bytes.maketrans(b"\t\r\v\f", b"    ")
_UNSAFE = re.compile(rb"[\\\x00]")  # a continuation (joins the next line) or a NUL (an error)
_EXACT = 2**53  # ints below this are exact doubles
_MANY_RUNS = 256  # kind changes in one chunk past which a run's fixed cost (~14 us) dominates


class _GiveUp(Exception):
    """The file is not regular: the general path reads it."""


def read_regular(
    path: str | Path, data: bytes | None = None, size: int | None = None, chunk: int = CHUNK
) -> ObjMesh | None:
    """The mesh of a regular OBJ file (or its bytes ``data``), read ``chunk`` bytes at a
    time; None when it is not regular. ``size``: the size the caller's check saw (a file that
    grows or shrinks while it is read is an InputError)."""
    path = Path(path)
    if size is None:
        size = len(data) if data is not None else path.stat().st_size
    reader = _Reader(size)
    try:
        for text in _pieces(path, data, size, chunk):
            reader.chunk(text)
        return reader.finish()
    except _GiveUp:
        return None


def _pieces(path: Path, data: bytes | None, size: int | None, chunk: int):
    """The text in chunks of about ``chunk`` bytes, each whole lines ending in a newline."""
    if data is not None:
        a = 0
        while a < len(data):
            e = data.find(b"\n", a + chunk - 1) + 1 or len(data)
            piece = data[a:e]
            yield piece if piece.endswith(b"\n") else piece + b"\n"
            a = e
        return
    total = 0
    with open(path, "rb") as fh:
        while piece := fh.read(chunk):
            if not piece.endswith(b"\n"):
                piece += fh.readline()  # the rest of the last line
            total += len(piece)
            if size is not None and total > size:
                raise InputError("file changed size while it was read", path)
            yield piece if piece.endswith(b"\n") else piece + b"\n"
    if size is not None and total != size:
        raise InputError("file changed size while it was read", path)


def _first_kind(text: bytes) -> int:
    """Kind (0 v, 1 vt, 2 vn, 3 f) of the first line, -1 for any other line."""
    for k, word in enumerate(_WORDS):
        if text.startswith(word):
            return k
    return -1


class _Reader:
    def __init__(self, size: int) -> None:
        self.line = 1  # 1-based number of the current chunk's first line
        self.offset = 0  # bytes before the current chunk
        self.left = size  # bytes from the current run to the end: sizes the arrays up front
        self.size = size
        self.counts = [0, 0, 0]  # v, vt, vn lines so far (relative indices count back from them)
        self.numbers = [_Growing(np.float64) for _ in range(3)]  # v, vt, vn numbers (flat)
        self.columns = [_Growing(np.int32) for _ in range(3)]  # 1-based v, vt, vn of each corner
        self.k: list[np.ndarray] = []  # corners of each f line, per run
        self.f_lines: list[tuple[int, int]] = []  # (first line, lines) of each f run
        self.missing = [False, False, False]  # a run whose corners lack vt / vn: dropped
        self.entries: list = []  # (line, keyword, name) of usemtl / g / o / mtllib lines
        self.first = True

    def chunk(self, text: bytes) -> None:
        if self.first:
            self.first = False
            if text.startswith(b"\xef\xbb\xbf"):
                raise _GiveUp
        size = len(text)
        if any(c in text for c in (b"\t", b"\r", b"\v", b"\f")):
            # as the general path: every such character a space; a CRLF's CR would only trail
            text = text.replace(b"\r\n", b"\n").translate(_WS)
        k = _first_kind(text)
        self.left = max(self.size - self.offset, len(text))
        n = self.run(k, text, strict=False) if k >= 0 else None
        if n is None:
            n = self.classified(text)
        self.line += n
        self.offset += size

    def run(self, k: int, text: bytes, strict: bool = True) -> int | None:
        """Read ``text`` (lines of kind ``k``, from line ``self.line``); its line count, or None
        if it is not one regular run (``strict``: give up instead)."""
        n = self.floats(k, text) if k < 3 else self.faces(text)
        if n is None and strict:
            raise _GiveUp
        return n

    def classified(self, text: bytes) -> int:
        """A chunk of several kinds: its lines classified, each run read on its own."""
        buf = np.frombuffer(text, np.uint8)
        ends = np.flatnonzero(buf == 10)
        starts = np.concatenate([[0], ends[:-1] + 1])
        last = len(buf) - 1
        c0 = buf[starts]
        c1 = buf[np.minimum(starts + 1, last)]
        c2 = buf[np.minimum(starts + 2, last)]
        sep1, sep2 = c1 == 32, c2 == 32  # a statement without numbers is left to the general path
        kind = np.full(len(starts), -1, np.int8)
        kind[(c0 == 118) & sep1] = 0
        kind[(c0 == 118) & (c1 == 116) & sep2] = 1
        kind[(c0 == 118) & (c1 == 110) & sep2] = 2
        kind[(c0 == 102) & sep1] = 3
        brk = np.flatnonzero(np.diff(kind) != 0) + 1
        if len(brk) > _MANY_RUNS:
            raise _GiveUp  # many small objects: the general path reads each kind in one block
        # other lines that can matter: names, indented or number-less statements; all of them
        # when the chunk holds a character only the general path reads (then one gives up)
        look = kind < 0
        if _UNSAFE.search(text) is None:
            look &= np.isin(c0, list(b"ugomvf "))
        base = self.line
        for a, b in zip(np.concatenate([[0], brk]), np.concatenate([brk, [len(kind)]]), strict=True):
            self.line = base + int(a)
            self.left = max(self.size - self.offset - int(starts[a]), len(text) - int(starts[a]))
            if kind[a] >= 0:
                self.run(int(kind[a]), text[starts[a] : ends[b - 1] + 1])
                continue
            for i in np.flatnonzero(look[a:b]) + a:
                self.other(text[starts[i] : ends[i]], base + int(i))
        self.line = base
        return len(starts)

    def other(self, line: bytes, number: int) -> None:
        """A line of no data kind: names kept, blank / comment / unknown ones skipped."""
        if _UNSAFE.search(line):
            raise _GiveUp
        cut = line.find(b"#")
        if cut >= 0:
            line = line[:cut]
        if line[:1] == b" " and line.strip():  # indented statement: the general path unindents
            raise _GiveUp
        if line[:1] in (b"v", b"f") and line.split()[0] in (b"v", b"vt", b"vn", b"f"):
            raise _GiveUp  # a statement of no numbers ('v' alone): the general path words it
        entry = name_entry(line)
        if entry is not None:
            self.entries.append((number, *entry))

    def floats(self, k: int, text: bytes) -> int | None:
        word = _WORDS[k][:-1]
        least, keep = _LEAST_KEEP[k]
        nl = text.find(b"\n")
        c = len(text[:nl].split()) - 1
        if c < least:
            return None
        n = text.count(b"\n")
        end = _line_end(text, nl, n)
        if end is None:
            return None
        flat = _fixed_point(text, word, n, c, end)
        if flat is None:
            if text.translate(None, _NUMBER) != (word + b" " * c + end) * n:
                return None
            try:
                flat = np.fromstring(text.translate(_KEYWORDS_TO_SPACE), sep=" ")
            except ValueError:
                raise _GiveUp from None
            if len(flat) != n * c:
                raise _GiveUp
        rows = self.numbers[k].extend(n * keep, self.left / len(text)).reshape(n, keep)
        if c == keep:
            rows[:] = flat.reshape(n, keep)
        else:
            rows[:] = 0  # the first ``keep``; missing ones are 0
            rows[:, : min(c, keep)] = flat.reshape(-1, c)[:, :keep]
        self.counts[k] += n
        return n

    def faces(self, text: bytes) -> int | None:
        nl = text.find(b"\n")
        head = text[2:nl].split()
        if len(head) < 3:
            return None
        n_slash, dbl = head[0].count(b"/"), b"//" in head[0]
        if n_slash > 2:
            return None
        shape = b" " + b"/" * n_slash  # what is left of a corner: its space and slashes
        n = text.count(b"\n")
        end = _line_end(text, nl, n)
        if end is None:
            return None
        k = polygon_sizes(text.translate(None, _DIGITS), shape, len(head), n, end)
        if k is None:
            return None
        total = int(k.sum())
        if dbl and text.count(b"//") != total:
            raise _GiveUp
        per = 1 + n_slash - dbl
        try:
            ints = np.fromstring(text.translate(_F_SLASH_TO_SPACE), sep=" ", dtype=np.int64)
        except ValueError:
            raise _GiveUp from None
        if len(ints) != total * per:
            raise _GiveUp
        lo, hi = int(ints.min()), int(ints.max())
        if lo == 0 or hi >= 2**31:
            raise _GiveUp  # index 0, or past any file the size limit allows: the general path
        table = ints.reshape(-1, per)
        fields = [0, 1 if n_slash >= 1 and not dbl else None, per - 1 if n_slash == 2 else None]
        for j, col in enumerate(fields):
            if col is None:
                self.missing[j] = True  # runs of other corner forms: vt / vn kept only if all
                continue
            a = self.columns[j].extend(len(table), self.left / len(text))
            a[:] = table[:, col]  # in range of int32: checked above
            if lo < 0 and a.min() < 0:  # relative: -1 is the last one defined above the run
                a[a < 0] += np.int32(self.counts[j] + 1)
                if a.min() < 1:
                    raise _GiveUp
        del ints, table
        self.k.append(k)
        self.f_lines.append((self.line, n))
        return n

    def finish(self) -> ObjMesh | None:
        pos, vt, vn = (g.done(keep) for g, keep in zip(self.numbers, (3, 2, 3), strict=True))
        self.numbers.clear()
        if not len(pos) or not self.k:
            return None  # the general path words it
        idx = []
        for column, values in zip(self.columns, (pos, vt, vn), strict=True):
            col = column.done() if column.n else None
            if col is not None:
                if col.max() > len(values):
                    return None  # past the last one: the general path words it
                col -= 1  # in place: a second column would be one more block (and a heap hole)
                # every index is checked, but vt / vn are used only if every corner has one
                col = None if self.missing[len(idx)] else col
            idx.append(col)
        col = None  # idx is the columns' only holder: assemble frees each once used
        self.columns.clear()
        if all(a.strides == (0,) for a in self.k) and len({int(a[0]) for a in self.k}) == 1:
            k = np.broadcast_to(self.k[0][0], (sum(len(a) for a in self.k),))
        else:
            k = np.concatenate(self.k)
        self.k.clear()
        runs, entries = self.f_lines, self.entries
        return assemble(
            pos, vt, vn, idx, k,
            lambda: np.concatenate([np.arange(a, a + n) for a, n in runs]),
            lambda tri_line: names_per_triangle(entries, tri_line), lambda line: line,
        )


class _Growing:
    """A 1-D array filled a run at a time and trimmed in place at the end (no concatenation,
    so no second copy). Its first size is what the rest of the file would hold at the first
    run's rate, an over-estimate for all but the last kind: pages never written are never
    resident. Past it, it grows to the same estimate made again (at least by an eighth; numpy
    zero-fills the new part). Views from ``extend`` must be gone before the next call:
    resizing moves the data."""

    def __init__(self, dtype) -> None:
        self.a = np.empty(0, dtype)
        self.n = 0

    def extend(self, m: int, scale: float) -> np.ndarray:
        """The next ``m`` items, to be filled; ``scale``: the rest of the file over this run."""
        if self.n + m > len(self.a):
            want = self.n + max(int(m * scale * 1.02) + 16, m)  # what the rest would hold
            if not len(self.a):
                try:
                    self.a = np.empty(want, self.a.dtype)
                except MemoryError:  # no overcommit (vm.overcommit_memory=2): grow instead
                    self.a = np.empty(m, self.a.dtype)
            else:  # zero-fills (so makes resident) only what is added: the estimate, again
                self.a.resize(max(want, self.n + m, len(self.a) + (len(self.a) >> 3)), refcheck=False)
        self.n += m
        return self.a[self.n - m : self.n]

    def done(self, width: int = 1) -> np.ndarray:
        """The items, an array of its own (rows of ``width``)."""
        a, self.a = self.a, np.empty(0, self.a.dtype)
        a.resize((self.n // width, width) if width > 1 else self.n, refcheck=False)
        return a  # owns its data (no view): the loader can seal it instead of copying


def _line_end(text: bytes, nl: int, n: int) -> bytes | None:
    """How the ``n`` lines end: b"\\n", or b" \\n" when the first has a trailing space (some
    exporters write one); then every line must (None if not). With the space proved to end
    every line, no line holds more numbers than its shape says, so a short one (two spaces
    in a row) makes the count fall short: it cannot be balanced by another."""
    if text[nl - 1 : nl] != b" ":
        return b"\n"
    return b" \n" if text.count(b" \n") == n else None


def _fixed_point(text: bytes, word: bytes, n: int, c: int, end: bytes = b"\n") -> np.ndarray | None:
    """The n * c numbers of a block of n lines ``word``, c numbers and ``end`` when each is
    [+-]digits.d digits with one d (no exponent), read exactly as ints; None otherwise."""
    # one point a number, nothing but digits and signs around it (this also is the shape check)
    if text.translate(None, b"0123456789+-") != (word + b" ." * c + end) * n:
        return None
    dot = text.find(b".")
    d = 0
    while text[dot + 1 + d : dot + 2 + d].isdigit():
        d += 1
    if not 0 < d <= 15:
        return None
    # each point is followed by d digits and a gap ('+' / '-' there would not parse as one int)
    if text.translate(_FRACTION_CHECK).count(b"." + b"0" * d + b" ") != n * c:
        return None
    try:
        ints = np.fromstring(text.translate(_KEYWORDS_TO_SPACE, b"."), sep=" ", dtype=np.int64)
    except ValueError:
        return None
    if len(ints) != n * c or ints.max() >= _EXACT or ints.min() <= -_EXACT:
        return None
    out = ints / float(10**d)
    zero = np.flatnonzero(ints == 0)
    if len(zero):  # '-0.000000' is -0.0, as strtod reads it
        a = np.frombuffer(text, np.uint8)
        gaps = np.flatnonzero(a == 32)  # shape-checked: each number follows exactly one space
        if end != b"\n":
            gaps = gaps.reshape(n, c + 1)[:, :c].ravel()  # not the trailing ones
        out[zero[a[gaps[zero] + 1] == 45]] = -0.0
    return out
