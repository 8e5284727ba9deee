"""Content hashes of a cell's inputs and outputs: sha256 of a file, or of a folder's listing.

A folder's hash covers every file under it as ``relative/path\\0sha256\\n`` lines in sorted
order, so renaming, adding or editing any file changes it; a .zip is hashed as one file.
File hashes are cached by (path, size, mtime_ns) for the life of the process, so checking a
resumed batch reads each unchanged file at most once.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

from texprep.errors import InputError

_CHUNK = 1 << 20
_CACHE: dict[tuple[str, int, int], str] = {}


def file_sha256(path: str | Path) -> str:
    """The sha256 hex digest of one file (InputError naming it if it cannot be read)."""
    path = Path(path)
    try:
        st = path.stat()
        key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
        if key in _CACHE:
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
    return _CACHE[key]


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
            digest.update(f"{rel}\0{file_sha256(full)}\n".encode())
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
