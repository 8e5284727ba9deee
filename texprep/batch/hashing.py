"""Content hashes of a cell's inputs and outputs: sha256 of a file, or of a folder's listing.

A folder's hash covers the files ingest would read from it (texprep.ingest.source.folder_files:
regular files, no hidden ones, symlinks only inside the folder) as ``relative/path\\0sha256\\n``
lines in sorted order, so renaming, adding or editing any of them changes it; a .zip is hashed
as one file. Only regular files are opened: a FIFO or a device never blocks or streams forever.
File hashes are cached by (path, size, mtime_ns): in memory for the life of the process, and
in ``<cache folder>/hashes.json`` between runs, so checking a resumed batch reads no file whose
size and modification time are unchanged.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import time
from pathlib import Path
from typing import Any

from texprep.errors import InputError, TexprepError

_CHUNK = 1 << 20
_CACHE: dict[tuple[str, int, int], str] = {}
_USED: set[tuple[str, int, int]] = set()  # looked up or computed since the last load_cache
CACHE_FORMAT = "texprep-hashes/1"
RACY_NS = 2_000_000_000


def file_sha256(path: str | Path) -> str:
    """The sha256 hex digest of one regular file (InputError naming it if it is not one or unreadable)."""
    path = Path(path)
    try:
        st = path.stat()
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"is not a regular file ({_kind(st.st_mode)}); refused", path)
        key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
        if key in _CACHE:
            _USED.add(key)
            return _CACHE[key]
        digest = hashlib.sha256()
        # O_NONBLOCK: a file swapped for a FIFO after the stat cannot block the open; fstat says
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with open(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise InputError("is not a regular file; refused", path)
            while chunk := fh.read(_CHUNK):
                digest.update(chunk)
    except FileNotFoundError:
        raise InputError("does not exist", path) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", path) from None
    _CACHE[key] = digest.hexdigest()
    _USED.add(key)
    return _CACHE[key]


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a device"),
                       (stat.S_ISBLK, "a device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a file"


def remember(path: str | Path, sha256: str) -> None:
    """Cache a hash computed elsewhere (a pool worker hashed the output it wrote)."""
    try:
        path = Path(path)
        st = path.stat()
    except OSError:
        return
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    _CACHE[key] = sha256
    _USED.add(key)


def load_cache(path: Path) -> None:
    """Add the hashes a previous run saved in ``path`` (a missing or bad file adds nothing)."""
    _USED.clear()
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("format") != CACHE_FORMAT:
            return
        # a file changed within a timestamp tick of the save may keep its size and mtime: not
        # trusted (as git treats "racy" index entries); 2 s covers the coarsest file systems
        trusted_before = int(doc["saved_ns"]) - RACY_NS
        for name, (size, mtime_ns, digest) in doc["files"].items():
            if int(mtime_ns) < trusted_before:
                _CACHE[(name, int(size), int(mtime_ns))] = str(digest)
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return


def save_cache(path: Path) -> None:
    """Keep the hashes this run used in ``path`` (best effort: it is only a cache)."""
    from texprep.atomic import write_text

    files = {name: [size, mtime, _CACHE[(name, size, mtime)]] for name, size, mtime in sorted(_USED)}
    try:
        doc = {"format": CACHE_FORMAT, "saved_ns": time.time_ns(), "files": files}
        write_text(path, json.dumps(doc) + "\n")
    except (OSError, TexprepError):
        pass


def content_hash(path: str | Path) -> dict[str, Any]:
    """``{"path", "kind", "sha256"}`` (+ ``"files"`` for a folder) describing one input's content."""
    path = Path(path)
    if path.is_dir():
        # imported for folders only (numpy comes with it)
        from texprep.ingest.source import folder_files

        digest = hashlib.sha256()
        files = folder_files(path)  # ingest's own scan: what a pack stage would read, nothing else
        for f in files:
            digest.update(os.fsencode(f"{f.name}\0{file_sha256(f.path)}\n"))  # a name need not be UTF-8
        return {"path": str(path), "kind": "folder", "sha256": digest.hexdigest(), "files": len(files)}
    return {"path": str(path), "kind": "file", "sha256": file_sha256(path)}


def input_hashes(inputs: dict[str, Path] | Any) -> dict[str, dict[str, Any]]:
    """Every named input's content hash, in name order (the first unreadable one raises)."""
    out = {}
    for name in sorted(inputs):
        try:
            out[name] = content_hash(inputs[name])
        except InputError as exc:
            raise InputError(f"input {name!r} {exc.message}", exc.path) from None
    return out


def clear_cache() -> None:
    _CACHE.clear()
    _USED.clear()
