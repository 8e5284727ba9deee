"""texprep.geometry.rows: the packed sorts and hashed row groups are np.unique's results."""

from __future__ import annotations

import numpy as np

from texprep.geometry import rows


def test_group_rows_survives_a_hash_collision(monkeypatch):
    monkeypatch.setattr(rows, "MIX", np.uint64(0))  # every row hashes to zero
    ids, n, first = rows.group_rows(np.array([3, 1, 3, 2]), np.array([0, 0, 0, 0]), first=True)
    assert n == 3 and ids[0] == ids[2] and len({ids[0], ids[1], ids[3]}) == 3
    assert sorted(first.tolist()) == [0, 1, 3]  # the lowest row of each group


def test_group_rows_restores_full_hash_order_within_equal_top_bits(monkeypatch):
    # with MIX = 1 a small value hashes to itself, so all of 4..7 share the top hash bits
    # (8 rows: the low 3 bits hold the row index) and only the full hash tells them apart
    monkeypatch.setattr(rows, "MIX", np.uint64(1))
    ids, n, first = rows.group_rows(np.array([5, 4, 5, 4, 6, 7, 6, 9]), first=True)
    assert n == 5 and ids.tolist() == [1, 0, 1, 0, 2, 3, 2, 4]  # rank of the hash
    assert first.tolist() == [1, 0, 4, 5, 7]


def test_packed_sort_is_a_stable_argsort():
    rng = np.random.default_rng(7)
    key = rng.integers(0, 50, 10_000)  # many ties
    order, ks = rows.sort_with_index(key.copy(), 6)
    np.testing.assert_array_equal(order, np.argsort(key, kind="stable"))
    np.testing.assert_array_equal(ks, np.sort(key))
    assert rows.sort_with_index(key, 63 - 13) is None  # key and index need 64 bits


def test_unique_is_np_unique_packed_or_not():
    rng = np.random.default_rng(3)
    for key in (rng.integers(0, 300, 5000), rng.integers(0, 2**60, 5000), np.zeros(0, np.int64),
                rng.integers(0, 9, 7).astype(np.int32)):
        want = np.unique(key, return_index=True, return_inverse=True)
        got = rows.unique(key.copy(), first=True)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b.reshape(-1))


def test_word_rows_grouped_by_hash_are_the_bit_identical_groups_of_np_unique():
    rng = np.random.default_rng(7)
    base = rng.random((500, 12)).astype(np.float32)
    r = base[rng.integers(0, 500, 3000)]
    r[:5, 0], r[5:10, 0] = -0.0, 0.0  # equal as floats, not as bits: kept apart
    r[10:15, 1] = np.float32("nan")
    r = np.ascontiguousarray(r)
    words = r.view(np.uint32)
    inverse, _, first = rows.group_rows(*words.T, first=True)
    _, f0, i0 = np.unique(r.view(np.dtype((np.void, 48))).ravel(), return_index=True, return_inverse=True)
    assert np.array_equal(first[inverse], f0[i0.ravel()])  # same partition, same first copy
    assert not rows.all_distinct(*words.T) and rows.all_distinct(*base.view(np.uint32).T)
