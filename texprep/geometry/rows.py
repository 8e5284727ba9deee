"""Equal rows and sorted keys without argsort: the one home of texprep's packed-sort tricks.

numpy's value sort (SIMD) is several times faster than argsort, so an argsort is a value sort of
``key << index_bits | index`` (a stable argsort: equal keys keep index order). Rows of several
columns are grouped by sorting a 64-bit hash of them the same way, and only the rows that share
a hash are compared (a collision takes an exact, slower grouping). See docs/performance.md.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

MIX = np.uint64(0x9E3779B97F4A7C15)  # golden-ratio odd constant for a cheap multiplicative hash


def bits(x: np.ndarray) -> np.ndarray:
    """Float64 bit patterns as int64, with -0.0 folded onto +0.0 so equal values match."""
    return np.ascontiguousarray(x + 0.0, dtype=np.float64).view(np.int64)


def index_bits(n: int) -> int:
    """Bits that hold an index below ``n`` (at least 1)."""
    return max(1, (n - 1).bit_length())


def sort_with_index(key: np.ndarray, key_bits: int, consume: bool = False) -> tuple[np.ndarray, np.ndarray] | None:
    """Stable argsort of non-negative int64 ``key`` (< 2**key_bits) as (order, key[order]).

    None when key and index do not fit in 63 bits. ``consume``: pack in ``key`` itself (one
    array less to allocate; the caller's key is gone).
    """
    nb = index_bits(len(key))
    if key_bits + nb > 63:
        return None
    if consume:
        packed = key
        packed <<= nb
    else:
        packed = key << nb
    packed |= np.arange(len(key), dtype=np.int64)
    packed.sort()
    order = packed & ((1 << nb) - 1)
    packed >>= nb
    return order, packed


def stable_order(key: np.ndarray, key_bits: int) -> tuple[np.ndarray, np.ndarray]:
    """(order, key[order]) of a stable sort of non-negative ``key`` < 2**key_bits; ``key`` is
    consumed (argsort when the packed pair does not fit)."""
    sorted_ = sort_with_index(key, key_bits, consume=True)
    if sorted_ is None:
        order = np.argsort(key, kind="stable")
        return order, key[order]
    return sorted_


class Unique(NamedTuple):
    """np.unique(key, return_index=True, return_inverse=True): sorted values, first index of
    each (None unless asked for), and each key's value id."""

    values: np.ndarray
    first: np.ndarray | None
    inverse: np.ndarray


def unique(key: np.ndarray, key_bits: int | None = None, consume: bool = False, first: bool = False) -> Unique:
    """np.unique of non-negative int64 ``key`` (< 2**key_bits, default from its maximum) with
    inverse (and ``first`` index), by one packed value sort; np.unique itself when the pair does
    not fit."""
    if key.dtype != np.int64:
        key, consume = key.astype(np.int64), True  # a copy of our own: the packing needs 64 bits
    if key_bits is None:
        key_bits = int(key.max()).bit_length() if len(key) else 0
    sorted_ = sort_with_index(key, key_bits, consume) if len(key) else None
    if sorted_ is None:
        values, index, inverse = np.unique(key, return_index=True, return_inverse=True)
        return Unique(values, index if first else None, inverse.reshape(-1))
    order, ks = sorted_
    new = np.empty(len(ks), bool)
    new[0] = True
    np.not_equal(ks[1:], ks[:-1], out=new[1:])
    inverse = np.empty(len(ks), np.int64)
    inverse[order] = np.cumsum(new) - 1
    return Unique(ks[new], order[new] if first else None, inverse)


def row_hash(cols) -> np.ndarray:
    """A 64-bit hash per row of unsigned or signed integer columns (4 or 8 bytes each)."""
    h = np.zeros(len(cols[0]), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for c in cols:
            h ^= c.view(np.uint64) if c.dtype.itemsize == 8 else c.view(np.uint32)
            h *= MIX
            h ^= h >> np.uint64(31)
    return h


class Groups(NamedTuple):
    """Equal rows: ``ids`` per row (dense, 0 .. count - 1, in the order of the rows' hashes),
    ``count`` and the first (lowest) row of each group, by id (None unless asked for)."""

    ids: np.ndarray
    count: int
    first: np.ndarray | None


def group_rows(*cols: np.ndarray, first: bool = False) -> Groups:
    """Groups of rows equal in every column (4- or 8-byte integers): sort a hash, verify only
    the duplicates; an exact lexsort grouping on a collision."""
    n = len(cols[0])
    if n == 0:
        return Groups(np.zeros(0, np.int64), 0, np.zeros(0, np.int64) if first else None)
    h = row_hash(cols)
    # sort (top hash bits, index) packed in one word, then restore full-hash order where
    # two rows share the top bits (rare: about n^2 / 2^(65 - log2 n) pairs)
    nb = index_bits(n)
    packed = (h >> np.uint64(nb)) << np.uint64(nb)
    packed |= np.arange(n, dtype=np.uint64)
    packed.sort()
    order = (packed & np.uint64((1 << nb) - 1)).astype(np.int64)
    hs = h[order]
    top = packed >> np.uint64(nb)
    tie = np.nonzero(top[1:] == top[:-1])[0]
    if len(tie) and (hs[tie + 1] < hs[tie]).any():
        m = np.unique(np.concatenate([tie, tie + 1]))  # whole runs of equal top bits
        order[m] = order[m][np.lexsort((hs[m], top[m]))]
        hs[m] = h[order[m]]
    del packed, top
    dup = np.nonzero(hs[1:] == hs[:-1])[0]
    a, b = order[dup], order[dup + 1]
    ids = np.empty(n, dtype=np.int64)
    if all(np.array_equal(c[a], c[b]) for c in cols):
        step = np.ones(n, dtype=np.int64)  # 1 where a group starts, but 0 at row 0: ids from 0
        step[0] = 0
        step[dup + 1] = 0
        ids[order] = np.cumsum(step)
        count = n - len(dup)
        starts = np.delete(np.arange(n), dup + 1) if first else None
    else:  # hash collision: exact (slower) grouping
        order = np.lexsort(cols[::-1])
        stacked = np.stack([c[order] for c in cols], axis=1)
        new = np.r_[True, np.any(stacked[1:] != stacked[:-1], axis=1)]
        ids[order] = np.cumsum(new) - 1
        count = int(new.sum())
        starts = np.flatnonzero(new) if first else None
    return Groups(ids, count, None if starts is None else order[starts])


def all_distinct(*cols: np.ndarray) -> bool:
    """Whether no two rows of the columns are equal, proved by distinct mixes (one plain sort);
    False may also mean a collision, which group_rows settles. The mix is lighter than
    row_hash (a multiply and a xor a column): it only needs to tell rows apart."""
    h = cols[0].astype(np.uint64)
    with np.errstate(over="ignore"):
        for c in cols[1:]:
            h *= MIX
            h ^= c.view(np.uint64) if c.dtype.itemsize == 8 else c.view(np.uint32)
    h.sort()
    return not (h[1:] == h[:-1]).any()
