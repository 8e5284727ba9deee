"""A strict OFF reader (Object File Format: OFF / COFF / NOFF / CNOFF headers, text only).

Layout: an optional header word, then ``n_vertices n_faces n_edges``, one vertex per line
(x y z, then whatever the variant adds), one face per line (k, then k 0-based indices, then
optional colour values). Indices must be integers in [0, n_vertices); polygons are
fan-triangulated. Errors are InputError naming the line.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.geometry.obj.grammar import token_starts


def read_off(path: str | Path, data: bytes | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, 3), triangles (T, 3)) of an OFF file; InputError naming the bad line."""
    path = Path(path)
    if data is None:
        data = path.read_bytes()
    if b"\x00" in data:
        raise InputError("not a text OFF file (it contains binary data)", path)
    text = re.sub(rb"#[^\n]*", b"", data.translate(bytes.maketrans(b"\t\r\v\f", b"    ")))
    lines = text.split(b"\n")
    numbered = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip()]
    if not numbered:
        raise InputError("empty OFF file", path)
    first, pos, line_no = numbered[0][1].split(), 1, numbered[0][0]
    if first[0].upper().endswith(b"OFF"):  # OFF, COFF, NOFF, CNOFF: the header word
        if b"BINARY" in numbered[0][1].upper():
            raise InputError("binary OFF is not supported", path)
        first = first[1:]
        if not first:  # the counts are on the next line
            if len(numbered) < 2:
                raise InputError("OFF header has no vertex / face counts", path)
            line_no, row = numbered[1]
            first, pos = row.split(), 2
    try:
        nv, nf = int(first[0]), int(first[1])
    except (ValueError, IndexError):
        raise InputError(f"line {line_no}: expected 'n_vertices n_faces n_edges'", path) from None
    if nv <= 0 or nf <= 0:
        raise InputError(f"line {line_no}: {nv} vertices and {nf} faces: nothing to load", path)
    if len(numbered) - pos < nv + nf:
        raise InputError(
            f"OFF header promises {nv} vertices and {nf} faces, the file has {len(numbered) - pos} lines for them",
            path,
        )
    vert = numbered[pos : pos + nv]
    face = numbered[pos + nv : pos + nv + nf]
    positions = _numbers(vert, path, 3)[:, :3]
    values, counts = _ragged(face, path)
    first_tok = np.concatenate([[0], np.cumsum(counts)[:-1]])
    k = values[first_tok]
    if (k != np.round(k)).any() or (k < 3).any() or (counts < k + 1).any():
        bad = int(np.flatnonzero((k != np.round(k)) | (k < 3) | (counts < k + 1))[0])
        raise InputError(f"line {face[bad][0]}: a face needs a corner count >= 3 and that many indices", path)
    k = k.astype(np.int64)
    take = np.repeat(first_tok + 1, k) + (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k))
    idx = values[take]
    owner = np.repeat(np.arange(len(k)), k)
    bad = (idx != np.round(idx)) | (idx < 0) | (idx >= nv)
    if bad.any():
        c = int(np.flatnonzero(bad)[0])
        v = idx[c]
        why = "is not an integer" if v != round(v) else f"vertices outside 0..{nv - 1} do not exist"
        raise InputError(f"line {face[owner[c]][0]}: vertex index {v:g}: {why} (the file has {nv})", path)
    idx = idx.astype(np.int64)
    n_tri = k - 2
    face_of = np.repeat(np.arange(len(k)), n_tri)
    c0 = np.concatenate([[0], np.cumsum(k)[:-1]])[face_of]
    step = np.arange(len(face_of)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    tris = np.stack([idx[c0], idx[c0 + step], idx[c0 + step + 1]], axis=1)
    return positions, tris


def _ragged(rows: list[tuple[int, bytes]], path: Path) -> tuple[np.ndarray, np.ndarray]:
    """All numbers of ``rows`` (flat) and how many each row has."""
    text = b"\n".join(r[1] for r in rows) + b"\n"
    a = np.frombuffer(text, np.uint8)
    counts = np.diff(np.searchsorted(token_starts(a), np.flatnonzero(a == 10), side="right"), prepend=0)
    try:
        values = np.fromstring(text, sep=" ")
    except ValueError:
        values = np.zeros(0)
    if len(values) != counts.sum():
        for no, row in rows:
            for tok in row.split():
                try:
                    float(tok)
                except ValueError:
                    raise InputError(f"line {no}: bad number '{tok.decode('utf-8', 'replace')}'", path) from None
    return values, counts


def _numbers(rows: list[tuple[int, bytes]], path: Path, least: int) -> np.ndarray:
    values, counts = _ragged(rows, path)
    if (counts < least).any():
        raise InputError(f"line {rows[int(np.flatnonzero(counts < least)[0])][0]}: a vertex needs x y z", path)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return np.stack([values[first + j] for j in range(least)], axis=1)
