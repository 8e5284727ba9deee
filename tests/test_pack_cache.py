"""The pack cache's size bound: least recently used first, only whole texprep entries, never in use."""

from __future__ import annotations

import os
import time

import pytest

from texprep.errors import InputError
from texprep.pack_cache import IN_USE_S, LIMIT_ENV, _size, limit_bytes, trim
from texprep.samples.packs import write_sample_pack
from texprep.stages.material import IngestOptions, cached_ingest


def _ingest(tmp_path, cache, name, size):
    raw = write_sample_pack(tmp_path / f"raw-{name}", size=size, normal="dx")
    return cached_ingest(raw, name, IngestOptions(pack=raw), cache).root


def _age(entry, seconds):
    t = time.time() - seconds
    os.utime(entry, (t, t))


def test_the_least_recently_used_entries_go_until_the_cache_fits(tmp_path):
    cache = tmp_path / "cache"
    old, mid, new = (_ingest(tmp_path, cache, n, s) for n, s in (("old", 64), ("mid", 64), ("new", 64)))
    _age(old, 3 * IN_USE_S)
    _age(mid, 2 * IN_USE_S)
    _age(new, 2 * IN_USE_S)
    each = _size(new)
    removed = trim(cache / "packs", keep=new, limit=2.5 * each)
    assert removed == [old] and not old.exists() and mid.exists() and new.exists()
    # below even one entry: everything but the entry in use goes
    assert trim(cache / "packs", keep=new, limit=0) == [mid] and new.exists()


def test_recently_used_edited_and_foreign_entries_are_never_removed(tmp_path):
    cache = tmp_path / "cache"
    busy, edited, keep = (_ingest(tmp_path, cache, n, 32) for n in ("busy", "edited", "keep"))
    _age(edited, 3 * IN_USE_S)  # busy stays recent: a run may be reading it
    [png] = sorted(edited.glob("*.png"))[:1]
    png.write_bytes(png.read_bytes() + b"\0")  # a user edited a file in it: not provably ours
    stray = cache / "packs" / "notes-0123456789abcdef"  # the entry's name form, not texprep's content
    stray.mkdir()
    (stray / "mine.txt").write_text("user data")
    _age(stray, 3 * IN_USE_S)
    assert trim(cache / "packs", keep=keep, limit=0) == []
    assert busy.exists() and edited.exists() and (stray / "mine.txt").read_text() == "user data"


def test_a_use_refreshes_the_entry_and_a_new_ingest_trims_by_the_environment(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    first = _ingest(tmp_path, cache, "first", 64)
    second = _ingest(tmp_path, cache, "second", 64)
    _age(first, 3 * IN_USE_S)
    _age(second, 3 * IN_USE_S)
    raw = tmp_path / "raw-first"
    cached_ingest(raw, "first", IngestOptions(pack=raw), cache)  # a hit: first is used again now
    assert time.time() - first.stat().st_mtime < 60
    monkeypatch.setenv(LIMIT_ENV, "0")
    _ingest(tmp_path, cache, "third", 16)
    assert first.exists() and not second.exists()  # second was the least recently used


@pytest.mark.parametrize("raw", ["lots", "-1", "nan"])
def test_a_bad_limit_is_a_one_line_error(monkeypatch, raw):
    monkeypatch.setenv(LIMIT_ENV, raw)
    with pytest.raises(InputError, match=f"^{LIMIT_ENV}="):
        limit_bytes()


def test_a_racing_writers_entry_that_lands_first_is_taken_whole(tmp_path, monkeypatch):
    """Two runs ingest one pack: the other's complete entry lands between our look-up and our
    swap. The first one wins: we return its pack, and nothing of ours is left in the cache."""
    import shutil

    import texprep.atomic as atomic
    from texprep.ingest import MANIFEST_NAME

    raw = write_sample_pack(tmp_path / "raw", size=32, normal="dx")
    theirs = cached_ingest(raw, "race", IngestOptions(pack=raw), tmp_path / "other").root
    cache = tmp_path / "cache"
    dest = cache / "packs" / theirs.name
    real = os.rename

    def rename(src, dst):
        if os.fspath(dst) == os.fspath(dest) and not dest.exists():
            shutil.copytree(theirs, dest)  # the racer's whole entry
            (dest / "racer.txt").write_text("first")
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "rename", rename)
    pack = cached_ingest(raw, "race", IngestOptions(pack=raw), cache)
    monkeypatch.undo()
    assert pack.root == dest and (dest / "racer.txt").read_text() == "first"
    assert (dest / MANIFEST_NAME).is_file() and sorted(p.name for p in (cache / "packs").iterdir()) == [dest.name]
