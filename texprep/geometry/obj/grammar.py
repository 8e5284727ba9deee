"""The one OBJ grammar both readers share: statements, line kinds, corner shapes, names.

A statement is a keyword and its fields on one line: ``v x y z [w | r g b]`` (at least 3
numbers, the first 3 kept), ``vt u [v [w]]`` (at least 1, the first 2 kept), ``vn x y z`` and
``f c c c ...`` (at least 3 corners, each ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``, 1-based or
negative indices); ``usemtl`` / ``g`` / ``o`` / ``mtllib`` name things; anything else is
ignored. The chunked reader (stream.py) reads the regular form of this grammar, the general
reader (general.py) all of it and words every error; both make the mesh with assemble.py.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

WORDS = (b"v", b"vt", b"vn", b"f")  # kind k's keyword
LEAST_KEEP = ((3, 3), (1, 2), (3, 3))  # numbers a v / vt / vn line needs, and keeps
WS = bytes.maketrans(b"\t\r\v\f", b"    ")  # all whitespace becomes one kind of space
NUMBER = b"0123456789.eE+-"  # the characters of a number as np.fromstring reads it
DIGITS = b"0123456789-"  # the characters of an index
F_SLASH_TO_SPACE = bytes.maketrans(b"f/", b"  ")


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


def line_kinds(buf: np.ndarray, starts: np.ndarray, bare: bool) -> tuple[np.ndarray, np.ndarray]:
    """(kind per line: 0 v, 1 vt, 2 vn, 3 f, -1 any other; first byte per line) of the text
    ``buf`` (ending in a newline) with lines at ``starts``. ``bare``: a keyword alone on its
    line is a statement too (the general reader words its error; the chunked one gives up)."""
    last = len(buf) - 1  # the final newline: reading past a line's end sees a separator
    c0 = buf[starts]
    c1 = buf[np.minimum(starts + 1, last)]
    c2 = buf[np.minimum(starts + 2, last)]
    sep1, sep2 = c1 == 32, c2 == 32
    if bare:
        sep1 |= c1 == 10
        sep2 |= c2 == 10
    kind = np.full(len(starts), -1, np.int8)
    kind[(c0 == 118) & sep1] = 0  # v
    kind[(c0 == 118) & (c1 == 116) & sep2] = 1  # vt
    kind[(c0 == 118) & (c1 == 110) & sep2] = 2  # vn
    kind[(c0 == 102) & sep1] = 3  # f
    return kind, c0


def corner_form(head: list[bytes]) -> tuple[int, bool, bytes] | None:
    """(slashes, whether '//', what is left of a corner without its digits: its space and
    slashes) of an f line's first corner ``head[0]``; None for fewer than 3 corners or more
    than 2 slashes (the general path's cases)."""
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


class RegularFaces(NamedTuple):
    """A block of f lines in one corner form: corners per line, the ints, the form."""

    k: np.ndarray
    ints: np.ndarray
    n_slash: int
    dbl: bool
    per: int  # fields per corner


def regular_faces(held: list, head: list[bytes], n: int, end: bytes = b"\n") -> RegularFaces | None:
    """The ``n`` f lines ``held.pop()`` (held only there, so freed before the ints are parsed)
    parsed when they are regular: each ``f`` and whole corners of ``head[0]``'s form (single
    spaces, each line ending in ``end``), else None.

    Checked on the text without its digits and minus signs: each line must be ``f`` and its
    corners' shapes (``f // // //``): the first line's on every line (one comparison), else
    any number of them (polygons of mixed sizes, counted from the line lengths). With as many
    ints as such lines hold, every field has one.
    """
    text = held.pop()
    form = corner_form(head)
    if form is None:
        return None
    n_slash, dbl, shape = form
    k = polygon_sizes(text.translate(None, DIGITS), shape, len(head), n, end)
    if k is None:
        return None
    total = int(k.sum())
    # 'a/b/c' has at most 3 fields; '//' in every corner rules out 'a/b/c' among 'a//c' ones
    if dbl and text.count(b"//") != total:
        return None
    per = 1 + n_slash - dbl
    spaced = text.translate(F_SLASH_TO_SPACE)
    del text  # the biggest buffer of the read: not held while the ints are parsed
    ints = tokens(spaced, np.int64)
    del spaced
    if len(ints) != total * per:  # a corner short of a field: an empty one
        return None
    return RegularFaces(k, ints, n_slash, dbl, per)


def tokens(text: bytes, dtype: type = np.float64) -> np.ndarray:
    """np.fromstring of the whitespace-separated numbers of ``text``; empty on a token it cannot
    read (so it never has the count the caller checks for)."""
    try:
        return np.fromstring(text, sep=" ", dtype=dtype)
    except ValueError:
        return np.zeros(0, dtype)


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
    return (list(mats), state(tri_line, mat_at, mat_id), list(groups),
            state(tri_line, grp_at, grp_id), libs)


def state(tri_line: np.ndarray, at: list[int], ids: list[int]) -> np.ndarray:
    """For each triangle, the id set by the last statement above its line (-1 if none)."""
    if not at or at[-1] < tri_line[0]:  # the usual case: one state above every face, or none
        # one value for all: a read-only broadcast view (no per-triangle memory)
        return np.broadcast_to(np.int64(ids[-1] if at else -1), (len(tri_line),))
    j = np.searchsorted(np.asarray(at), tri_line, side="right") - 1
    return np.where(j >= 0, np.asarray(ids, np.int64)[np.maximum(j, 0)], -1)


def token_starts(a: np.ndarray) -> np.ndarray:
    """Offsets where a token starts in ``a`` (bytes <= 32 separate tokens)."""
    solid = a > 32
    starts = np.flatnonzero(solid[1:] & ~solid[:-1]) + 1
    return np.concatenate([[0], starts]) if len(a) and solid[0] else starts
