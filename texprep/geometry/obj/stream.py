"""The OBJ reader's chunked path: a regular file read about 1 MB at a time, never held whole.

Regular: runs of ``v`` / ``vt`` / ``vn`` / ``f`` lines each of one shape (single spaces, no
comment after a statement; the corners of an f run of one form, any polygon sizes), with blank,
comment, ``usemtl`` / ``g`` / ``o`` / ``mtllib`` and other lines between the runs; CRLF line
ends are read as LF and tabs as spaces (as the general path does), and a run's lines may all
end in one space. A chunk that is one run is proved so by its shape check alone (the text
without its numbers' characters is the keyword and one space per number on every line); only
a chunk where the kind changes has its lines classified. Anything else (a backslash, an
indented statement, a line of another shape, an index out of range) returns None and read_obj
reads the file with the general path (general.py), which words every error: both give the same
arrays (tests/test_readers_obj*.py).

Numbers of one fixed decimal count (``%.6f``: what exporters write) are read as ints with the
point deleted and divided by 10**d: an int below 2**53 and 10**d are exact doubles, so the one
correctly rounded division is the double nearest the decimal, as strtod gives it; ``-0.000000``
keeps its sign. Other numbers go through np.fromstring. Indices are kept as 0-based int32
columns; a vt / vn column equal to the v one (``f a/a/a``) is the v column itself.

A chunk is parsed on its own (_parse needs nothing from the rest of the file), so with THREADS
= 2 this thread and a worker parse chunks at once (np.fromstring and numpy's passes release the
GIL; bytes.translate holds it), and _Reader adds them in file order: relative indices, line
numbers and array sizes depend on what came before. The arrays are the same for 1 or 2 threads.
"""

from __future__ import annotations

import os
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

import numpy as np

from texprep.errors import InputError
from texprep.geometry.obj import grammar
from texprep.geometry.obj.assemble import assemble

CHUNK = 1 << 20  # bytes read at a time: bounds the text held, and a chunk stays in cache
_KEYWORDS_TO_SPACE = bytes.maketrans(b"vtn", b"   ")  # safe once the shape check passed
_EXACT = 2**53  # ints below this are exact doubles
THREADS = min(2, os.cpu_count() or 1)  # chunks parsed at once (numpy parses without the GIL)
_AHEAD = 2  # chunks queued per worker: keeps it busy while this thread parses one
_HELD = 8  # parsed chunks held at most before the oldest is waited for
_MANY_RUNS = 256  # kind changes in one chunk past which a run's fixed cost dominates


class _GiveUp(Exception):
    """The file is not regular: the general path reads it."""


def read_regular(
    path: str | Path,
    data: bytes | None = None,
    size: int | None = None,
    chunk: int = CHUNK,
    threads: int | None = None,
) -> grammar.ObjMesh | None:
    """The mesh of a regular OBJ file (or its bytes ``data``), read ``chunk`` bytes at a
    time; None when it is not regular. ``size``: the size the caller's check saw (a file that
    grows or shrinks while it is read is an InputError). ``threads`` parse chunks at once
    (default THREADS); the arrays are the same for any count."""
    path = Path(path)
    if size is None:
        size = len(data) if data is not None else path.stat().st_size
    reader = _Reader(size)
    pieces = _pieces(path, data, size, chunk)
    threads = THREADS if threads is None else threads
    try:
        if threads > 1 and size > chunk:  # one chunk: nothing to share
            _parse_in_threads(reader, pieces, threads)
        else:
            for i, text in enumerate(pieces):
                reader.add(len(text), _parse(text, i == 0))
        return reader.finish()
    except _GiveUp:
        return None


def _parse_in_threads(reader: _Reader, pieces, threads: int) -> None:
    """Chunks parsed by this thread and ``threads - 1`` workers: a chunk goes to a worker while
    one has room in its queue, else this thread parses it (so a machine whose other cores are
    busy gets about one thread's speed); parsed chunks are added in file order. Every worker
    is joined before this returns or raises."""
    workers = threads - 1
    pool = ThreadPoolExecutor(workers, thread_name_prefix="texprep-obj")
    queued: deque = deque()  # (size, Future or _Parsed), in file order
    try:
        for i, text in enumerate(pieces):
            if sum(isinstance(p, Future) and not p.done() for _, p in queued) < _AHEAD * workers:
                queued.append((len(text), pool.submit(_parse, text, i == 0)))
            else:  # the workers are busy: this thread's share
                queued.append((len(text), _parse(text, i == 0)))
            while queued and (len(queued) > _HELD or _ready(queued[0][1])):
                _add(reader, *queued.popleft())
        while queued:
            _add(reader, *queued.popleft())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _ready(parsed) -> bool:
    return not isinstance(parsed, Future) or parsed.done()


def _add(reader: _Reader, size: int, parsed) -> None:
    reader.add(size, parsed.result() if isinstance(parsed, Future) else parsed)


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


def _unsafe(text: bytes) -> bool:
    """A continuation (a backslash joins the next line) or a NUL (an error): the general path's.
    Two memchr scans: faster than a regular expression's character class."""
    return b"\\" in text or b"\x00" in text


def _first_kind(text: bytes) -> int:
    """Kind (0 v, 1 vt, 2 vn, 3 f) of the first line, -1 for any other line."""
    for k, word in enumerate(grammar.WORDS):
        if text.startswith(word + b" "):
            return k
    return -1


class _Floats(NamedTuple):
    """A parsed run of v / vt / vn lines: ``rows`` (n, kept numbers)."""

    kind: int
    line: int  # its first line, counted from the chunk's first (0)
    start: int  # its first byte in the chunk's text, and its length: size the arrays
    length: int
    rows: np.ndarray


class _Faces(NamedTuple):
    """A parsed run of f lines: ``k`` corners each, the 1-based v / vt / vn index of each
    corner (None: the run's corners have none) and the largest of each (0 for None),
    ``same``: whether the vt / vn ones are the v ones (``f a/a/a``), ``relative``: some index
    is negative (then ``same`` is all False: they count back from different lines)."""

    line: int
    start: int
    length: int
    k: np.ndarray
    columns: list
    highs: list
    same: list
    relative: bool


class _Parsed(NamedTuple):
    """A chunk parsed on its own (so in any thread, in any order): its runs and names."""

    length: int  # of its text as read (CRLF as LF)
    lines: int
    runs: list
    entries: list  # (line counted from the chunk's first, keyword, name)


def _parse(text: bytes, first: bool) -> _Parsed:
    """The chunk ``text`` (``first``: the file's first); raises _GiveUp if it is not regular."""
    if first and text.startswith(b"\xef\xbb\xbf"):
        raise _GiveUp
    if any(c in text for c in (b"\t", b"\r", b"\v", b"\f")):
        # as the general path: every such character a space; a CRLF's CR would only trail
        text = text.replace(b"\r\n", b"\n").translate(grammar.WS)
    k = _first_kind(text)
    run = _run(k, text, 0, 0, strict=False) if k >= 0 else None
    if run is not None:
        lines = len(run.rows) if isinstance(run, _Floats) else len(run.k)
        return _Parsed(len(text), lines, [run], [])
    return _classified(text)


def _run(k: int, text: bytes, line: int, start: int, strict: bool = True):
    """``text`` (lines of kind ``k``, the chunk's ``line``-th on, at byte ``start``) parsed, or
    None if it is not one regular run (``strict``: give up instead)."""
    run = _floats(k, text, line, start) if k < 3 else _faces(text, line, start)
    if run is None and strict:
        raise _GiveUp
    return run


def _classified(text: bytes) -> _Parsed:
    """A chunk of several kinds: its lines classified, each run parsed on its own."""
    buf = np.frombuffer(text, np.uint8)
    ends = np.flatnonzero(buf == 10)
    starts = np.concatenate([[0], ends[:-1] + 1])
    kind, c0 = grammar.line_kinds(buf, starts, bare=False)  # a statement without numbers: the general path's
    brk = np.flatnonzero(np.diff(kind) != 0) + 1
    if len(brk) > _MANY_RUNS:
        raise _GiveUp  # many small objects: the general path reads each kind in one block
    # other lines that can matter: names, indented or number-less statements; all of them
    # when the chunk holds a character only the general path reads (then one gives up)
    look = kind < 0
    if not _unsafe(text):
        look &= np.isin(c0, list(b"ugomvf "))
    runs, entries = [], []
    for a, b in zip(np.concatenate([[0], brk]), np.concatenate([brk, [len(kind)]]), strict=True):
        if kind[a] >= 0:
            runs.append(_run(int(kind[a]), text[starts[a] : ends[b - 1] + 1], int(a), int(starts[a])))
            continue
        for i in np.flatnonzero(look[a:b]) + a:
            entry = _other(text[starts[i] : ends[i]])
            if entry is not None:
                entries.append((int(i), *entry))
    return _Parsed(len(text), len(starts), runs, entries)


def _other(line: bytes):
    """(keyword, name) of a line of no data kind that names something, None for a blank,
    comment or unknown one."""
    if _unsafe(line):
        raise _GiveUp
    cut = line.find(b"#")
    if cut >= 0:
        line = line[:cut]
    if line[:1] == b" " and line.strip():  # indented statement: the general path unindents
        raise _GiveUp
    if line[:1] in (b"v", b"f") and line.split()[0] in (b"v", b"vt", b"vn", b"f"):
        raise _GiveUp  # a statement of no numbers ('v' alone): the general path words it
    return grammar.name_entry(line)


def _floats(k: int, text: bytes, line: int, start: int) -> _Floats | None:
    word = grammar.WORDS[k]
    least, keep = grammar.LEAST_KEEP[k]
    shape = _shape(text)
    if shape is None:
        return None
    nl, n, end = shape
    c = len(text[:nl].split()) - 1
    if c < least:
        return None
    flat = _fixed_point(text, word, n, c, end)
    if flat is None:
        if text.translate(None, grammar.NUMBER) != (word + b" " * c + end) * n:
            return None
        flat = grammar.tokens(text.translate(_KEYWORDS_TO_SPACE))
        if len(flat) != n * c:
            raise _GiveUp
    if c >= keep:
        rows = flat.reshape(n, c)[:, :keep]  # the first ``keep``
    else:
        rows = np.zeros((n, keep))  # missing ones are 0
        rows[:, :c] = flat.reshape(n, c)
    return _Floats(k, line, start, len(text), rows)


def _faces(text: bytes, line: int, start: int) -> _Faces | None:
    shape = _shape(text)
    if shape is None:
        return None
    nl, n, end = shape
    got = grammar.regular_faces([text], text[2:nl].split(), n, end)
    if got is None:
        return None
    k, ints, n_slash, dbl, per = got
    lo, hi = int(ints.min()), int(ints.max())
    if lo == 0 or hi >= 2**31 or lo <= -(2**31):
        raise _GiveUp  # index 0, or past any file the size limit allows (int32 would wrap it)
    table = ints.reshape(-1, per)
    fields = [0, 1 if n_slash >= 1 and not dbl else None, per - 1 if n_slash == 2 else None]
    columns = [None if col is None else table[:, col] for col in fields]
    highs = [0 if col is None else int(col.max()) for col in columns]  # here, not in the end
    same = [lo > 0 and col is not None and np.array_equal(col, columns[0]) for col in columns]
    return _Faces(line, start, len(text), k, columns, highs, same, lo < 0)


class _Reader:
    """The parsed chunks, added in file order, into one array per kind and one column per
    index."""

    def __init__(self, size: int) -> None:
        self.line = 1  # 1-based number of the current chunk's first line
        self.offset = 0  # bytes before the current chunk
        self.size = size
        self.counts = [0, 0, 0]  # v, vt, vn lines so far (relative indices count back from them)
        self.numbers = [_Growing(np.float64) for _ in range(3)]  # v, vt, vn numbers (flat)
        self.columns = [_Growing(np.int32) for _ in range(3)]  # 0-based v, vt, vn of each corner
        self.highs = [0, 0, 0]  # the largest 1-based index in each column (a relative one is
        # never past the lines above it)
        self.k: list[np.ndarray] = []  # corners of each f line, per run
        self.f_lines: list[tuple[int, int]] = []  # (first line, lines) of each f run
        self.missing = [False, False, False]  # a run whose corners lack vt / vn: dropped
        self.alias = [False, True, True]  # vt / vn the v column in every run so far: not kept
        self.entries: list = []  # (line, keyword, name) of usemtl / g / o / mtllib lines

    def add(self, size: int, parsed: _Parsed) -> None:
        """The next chunk (``size`` bytes in the file), parsed."""
        for run in parsed.runs:
            # the rest of the file over this run: the arrays are sized as if it were all this
            scale = max(self.size - self.offset - run.start, parsed.length - run.start) / run.length
            if isinstance(run, _Floats):
                rows = run.rows
                self.numbers[run.kind].extend(rows.size, scale).reshape(rows.shape)[:] = rows
                self.counts[run.kind] += len(rows)
            else:
                self.faces(run, scale)
        self.entries.extend((self.line + i, word, name) for i, word, name in parsed.entries)
        self.line += parsed.lines
        self.offset += size

    def faces(self, run: _Faces, scale: float) -> None:
        for j, col in enumerate(run.columns):
            self.highs[j] = max(self.highs[j], run.highs[j])
            if col is None:  # runs of other corner forms: vt / vn kept only if all have them
                self.missing[j], self.alias[j] = True, False
                self.columns[j] = _Growing(np.int32)  # dropped; later indices still checked
                continue
            if self.missing[j] or (self.alias[j] and run.same[j]):
                if run.relative and int(col.min()) < -self.counts[j]:
                    raise _GiveUp  # reaches before the first: the general path words it
                continue
            if self.alias[j]:  # no longer the v column: it starts as the v column so far
                self.alias[j] = False
                before = self.columns[0].n - len(col)
                m = before + len(col)
                a = self.columns[j].extend(m, (before + len(col) * scale) / m)  # sized as above
                a[:before] = self.columns[0].a[:before]
                a = a[before:]
            else:
                a = self.columns[j].extend(len(col), scale)
            np.subtract(col, 1, out=a, casting="unsafe")  # 0-based; int32 range checked by _faces
            if run.relative and a.min() < 0:  # relative: -1 is the last one defined above the run
                a[a < 0] += np.int32(self.counts[j] + 1)
                if a.min() < 0:
                    raise _GiveUp
        self.k.append(run.k)
        self.f_lines.append((self.line + run.line, len(run.k)))

    def finish(self) -> grammar.ObjMesh | None:
        pos, vt, vn = (g.done(keep) for g, keep in zip(self.numbers, (3, 2, 3), strict=True))
        self.numbers.clear()
        if not len(pos) or not self.k:
            return None  # the general path words it
        idx = []
        for j, (column, values) in enumerate(zip(self.columns, (pos, vt, vn), strict=True)):
            if self.highs[j] > len(values):
                return None  # past the last one: the general path words it
            # every index is checked, but vt / vn are used only if every corner has one
            if self.missing[j]:
                idx.append(None)
            else:  # the v column itself when equal: assemble sees 'is' (no compare, no copy)
                idx.append(idx[0] if self.alias[j] else column.done())
        self.columns.clear()  # idx is the columns' only holder: assemble frees each once used
        if all(a.strides == (0,) for a in self.k) and len({int(a[0]) for a in self.k}) == 1:
            k = np.broadcast_to(self.k[0][0], (sum(len(a) for a in self.k),))
        else:
            k = np.concatenate(self.k)
        self.k.clear()
        runs, entries = self.f_lines, self.entries
        return assemble(
            pos, vt, vn, idx, k,
            lambda: np.concatenate([np.arange(a, a + n) for a, n in runs]),
            lambda tri_line: grammar.names_per_triangle(entries, tri_line), lambda line: line,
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


def _lines(text: bytes) -> int:
    """The newlines in ``text``: numpy counts faster than bytes.count here, without the GIL."""
    return int(np.count_nonzero(np.frombuffer(text, np.uint8) == 10))


def _shape(text: bytes) -> tuple[int, int, bytes] | None:
    """(first newline, lines, how they end) of a run's ``text``; None if not every line ends
    as the first (``_line_end``)."""
    nl = text.find(b"\n")
    n = _lines(text)
    end = _line_end(text, nl, n)
    return None if end is None else (nl, n, end)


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
    # after each point: d digits (their least byte is '0' or more: no gap, no sign) and a gap
    # (a space or newline: a byte of 32 or less); numpy finds them without holding the GIL
    a = np.frombuffer(text, np.uint8)
    dots = np.flatnonzero(a == 46)  # one a number: the shape check
    if dots[-1] + d + 1 >= len(a):
        return None
    least = a[1:]  # least[i]: the least of the j bytes after byte i, for j = 1 ... d
    for j in range(1, d):
        least = np.minimum(least[:-1], a[j + 1 :])
    if not ((least[dots] >= 48).all() and (a[dots + d + 1] <= 32).all()):
        return None
    ints = grammar.tokens(text.translate(_KEYWORDS_TO_SPACE, b"."), np.int64)  # empty: a sign inside
    if len(ints) != n * c or ints.max() >= _EXACT or ints.min() <= -_EXACT:
        return None
    out = ints / float(10**d)
    zero = np.flatnonzero(ints == 0)
    if len(zero):  # '-0.000000' is -0.0, as strtod reads it
        gaps = np.flatnonzero(a == 32)  # shape-checked: each number follows exactly one space
        if end != b"\n":
            gaps = gaps.reshape(n, c + 1)[:, :c].ravel()  # not the trailing ones
        out[zero[a[gaps[zero] + 1] == 45]] = -0.0
    return out
