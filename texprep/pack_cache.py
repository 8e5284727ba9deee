"""The pack cache's size bound: least recently used ingested packs go first.

``material.ingest`` keeps ingested packs in ``<cache>/packs/<name>-<16 hex>`` (docs/bake.md).
After it adds one, the folder is trimmed to ``$TEXPREP_CACHE_MB`` (default 2048 MB): whole
entries are removed, least recently used first (a use touches the entry's folder). Removed
only: entries whose name has that form and whose every file texprep's ingest record lists with
its hash (texprep/ownership.py), never one used in the last ``IN_USE_S`` seconds (a run may
be reading it), never the entry just used. Anything else in the folder is left as it is.
"""

from __future__ import annotations

import contextlib
import os
import re
import time
from pathlib import Path

from texprep.errors import InputError

LIMIT_ENV = "TEXPREP_CACHE_MB"
DEFAULT_LIMIT_MB = 2048.0
IN_USE_S = 600.0  # a bake reads its pack for seconds; ten minutes leaves a wide margin
_ENTRY = re.compile(r".+-[0-9a-f]{16}")


def limit_bytes() -> float:
    """The bound in bytes from $TEXPREP_CACHE_MB (0: keep only the entry in use)."""
    raw = os.environ.get(LIMIT_ENV, "").strip()
    if not raw:
        return DEFAULT_LIMIT_MB * 2**20
    try:
        value = float(raw)
    except ValueError:
        value = -1.0
    if not value >= 0:
        raise InputError(f"{LIMIT_ENV}={raw!r} is not a size in MB (a number >= 0)")
    return value * 2**20


def touch(entry: Path) -> None:
    """Mark ``entry`` used now (its folder's mtime is the LRU clock)."""
    with contextlib.suppress(OSError):  # a read-only cache still serves, it just is not trimmed
        os.utime(entry)


def _size(folder: Path) -> int:
    total = 0
    for root, _dirs, files in os.walk(folder):
        for name in files:
            with contextlib.suppress(OSError):
                total += os.lstat(os.path.join(root, name)).st_size
    return total


def _ours(entry: Path) -> bool:
    """Every file in ``entry`` is listed, unedited, in texprep's ingest record."""
    from texprep.ownership import _foreign, read_record

    return read_record(entry) is not None and _foreign(entry, "ingest", False) is None


def trim(packs: Path, keep: Path, limit: float | None = None) -> list[Path]:
    """Remove least recently used entries of ``packs`` until it fits ``limit`` bytes; return them."""
    from texprep.atomic import _discard

    limit = limit_bytes() if limit is None else limit
    entries = []
    try:
        with os.scandir(packs) as it:
            for e in it:
                if e.is_dir(follow_symlinks=False) and _ENTRY.fullmatch(e.name):
                    entries.append((e.stat(follow_symlinks=False).st_mtime, Path(e.path)))
    except OSError:
        return []
    sizes = {path: _size(path) for _, path in entries}
    total = sum(sizes.values())
    removed: list[Path] = []
    now = time.time()
    for mtime, path in sorted(entries):  # oldest use first
        if total <= limit:
            break
        if path == keep or now - mtime < IN_USE_S or not _ours(path):
            continue
        try:
            _discard(path, path.name)  # marked first: a kill midway leaves it recognisable
        except OSError:
            continue
        total -= sizes[path]
        removed.append(path)
    return removed
