"""Atomic writes: a failure leaves nothing behind, not even the parent folders it made."""

import pytest

from texprep.atomic import atomic_dir, atomic_path, write_text


def test_failed_file_write_leaves_nothing(tmp_path):
    target = tmp_path / "a" / "b" / "out.glb"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("boom")
    assert not (tmp_path / "a").exists()


def test_failed_dir_write_leaves_nothing_and_keeps_old_output(tmp_path):
    target = tmp_path / "out"
    write_text(target / "keep.txt", "old")
    with pytest.raises(RuntimeError), atomic_dir(target) as tmp:
        (tmp / "new.txt").write_text("new")
        raise RuntimeError("boom")
    assert [p.name for p in target.iterdir()] == ["keep.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_successful_dir_write_replaces_old_output(tmp_path):
    target = tmp_path / "out"
    write_text(target / "old.txt", "old")
    with atomic_dir(target) as tmp:
        (tmp / "new.txt").write_text("new")
    assert [p.name for p in target.iterdir()] == ["new.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_folder_that_appears_before_the_swap_is_kept_and_the_write_fails_whole(tmp_path, monkeypatch):
    """Another writer's folder lands between our "is it there?" and our rename: atomic_dir never
    replaces a folder its caller did not check, so it fails naming the target, keeps the other
    folder as it is and leaves no staging behind (the pack cache then takes the racer's entry:
    tests/test_pack_cache.py)."""
    import os

    import texprep.atomic as atomic
    from texprep.errors import InputError

    target = tmp_path / "entry"
    real = os.rename

    def rename(src, dst):  # the other run's folder lands right before our rename onto target
        if os.fspath(dst) == os.fspath(target) and not target.exists():
            target.mkdir()
            (target / "theirs.txt").write_text("theirs")
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "rename", rename)
    with pytest.raises(InputError, match="entry"), atomic_dir(target) as tmp:
        (tmp / "ours.txt").write_text("ours")
    monkeypatch.undo()
    assert [p.name for p in target.iterdir()] == ["theirs.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["entry"]
