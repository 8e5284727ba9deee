"""Content hashes of a cell's inputs and outputs: sha256 of a file, or of a folder's listing.

A folder's hash covers every file under it as ``relative/path\\0sha256\\n`` lines in sorted
order, so renaming, adding or editing any file changes it; a .zip is hashed as one file.
File hashes are cached by (path, size, mtime_ns): in memory for the life of the process, and
in ``<cache folder>/hashes.json`` between runs, so checking a resumed batch reads no file whose
size and modification time are unchanged.
"""

from __future__ import annotations

import hashlib
import json
import os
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
    """The sha256 hex digest of one file (InputError naming it if it cannot be read)."""
    path = Path(path)
    try:
        st = path.stat()
        key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
        if key in _CACHE:
            _USED.add(key)
            return _CACHE[key]
        digest = hashlib.sha256()
        with open(path, "rb") as fh:
            while chunk := fh.read(_CHUNK):
                digest.update(chunk)
    except FileNotFoundError:
        raise InputError("does not exist", path) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", path) from None
    _CACHE[key] = digest.hexdigest()
    _USED.add(key)
    return _CACHE[key]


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


def folder_files(root: Path) -> list[tuple[str, Path]]:
    """Every file under ``root`` as (posix relative path, path), sorted; symlinked folders skipped."""
    found = []
    for folder, dirs, files in os.walk(root):
        dirs.sort()
        for name in files:
            full = Path(folder, name)
            found.append((full.relative_to(root).as_posix(), full))
    return sorted(found)


def content_hash(path: str | Path) -> dict[str, Any]:
    """``{"path", "kind", "sha256"}`` (+ ``"files"`` for a folder) describing one input's content."""
    path = Path(path)
    if path.is_dir():
        digest = hashlib.sha256()
        files = folder_files(path)
        for rel, full in files:
            digest.update(os.fsencode(f"{rel}\0{file_sha256(full)}\n"))  # a name need not be UTF-8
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
