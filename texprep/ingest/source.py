"""Open a pack (folder or .zip) as a list of files on disk; zips are checked then extracted."""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from texprep.errors import InputError
from texprep.ingest.naming import IMAGE_EXTS


@dataclass(frozen=True)
class PackFile:
    """One file of a pack: its name inside the pack and where it can be read now."""

    name: str  # relative posix path in the folder, or the zip member name
    path: Path
    label: str  # what to show users: the file path, or "pack.zip:member"


def _unsafe_member(name: str) -> bool:
    """Zip-slip: absolute names, drive letters, backslash paths or any '..' component."""
    if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
        return True
    return any(part == ".." for part in name.replace("\\", "/").split("/"))


def _skip(parts: tuple[str, ...]) -> bool:
    """Hidden files and macOS resource forks are never part of a material."""
    return any(p.startswith(".") or p == "__MACOSX" for p in parts)


def _zip_files(zpath: Path, dest: Path, max_bytes: int) -> list[PackFile]:
    try:
        zf = zipfile.ZipFile(zpath)
    except (zipfile.BadZipFile, OSError) as exc:
        raise InputError(f"not a readable zip file: {exc}", zpath) from None
    with zf:
        infos = zf.infolist()
        for info in infos:  # refuse the whole archive before extracting anything
            if _unsafe_member(info.filename):
                raise InputError(f"unsafe entry name {info.filename!r} (absolute or '..')", zpath)
        files = []
        for i, info in enumerate(infos):
            member = PurePosixPath(info.filename)
            if info.is_dir() or _skip(member.parts):
                continue
            label = f"{zpath}:{info.filename}"
            if member.suffix.lower() not in IMAGE_EXTS:  # listed but never extracted
                files.append(PackFile(info.filename, Path(), label))
                continue
            if info.file_size > max_bytes:
                raise InputError(f"zip entry is {info.file_size} bytes, over {max_bytes}", label)
            target = dest / f"{i:05d}{member.suffix.lower()}"  # our own name: no path from the zip
            try:
                with zf.open(info) as src, target.open("wb") as out:
                    shutil.copyfileobj(src, out, 1 << 20)
            except (zipfile.BadZipFile, OSError, EOFError) as exc:
                raise InputError(f"cannot extract: {exc}", label) from None
            files.append(PackFile(info.filename, target, label))
    return files


def _dir_files(root: Path, exclude: Path | None = None) -> list[PackFile]:
    """Every file under ``root`` except hidden ones and those under ``exclude`` (the output)."""
    files = []
    skip_dir = exclude.resolve() if exclude is not None else None
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if skip_dir is not None and (skip_dir == p.resolve() or skip_dir in p.resolve().parents):
            continue  # an output folder inside the pack: its files are ours, not the pack's
        if p.is_file() and not _skip(rel.parts):
            files.append(PackFile(rel.as_posix(), p, str(p)))
    return files


@contextlib.contextmanager
def open_pack(
    path: str | Path, max_bytes: int, exclude: str | Path | None = None
) -> Iterator[tuple[str, list[PackFile]]]:
    """Yield (kind, files) for a folder or a .zip; a zip's images live in a temp dir meanwhile.

    ``exclude`` (the output folder) is left out of a folder's listing when it lies inside it.
    """
    path = Path(path)
    if path.is_dir():
        yield "dir", _dir_files(path, None if exclude is None else Path(exclude))
    elif path.is_file() and zipfile.is_zipfile(path):
        with tempfile.TemporaryDirectory(prefix="texprep-zip-") as tmp:
            yield "zip", _zip_files(path, Path(tmp), max_bytes)
    elif path.exists():
        raise InputError("not a folder or a .zip file", path)
    else:
        raise InputError("no such file or folder", path)
