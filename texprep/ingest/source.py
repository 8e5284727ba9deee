"""Open a pack (folder or .zip) as a list of files on disk; zips are checked then extracted.

Containment: a folder's symlinks must stay inside the folder, a zip's names must be relative,
and a zip is extracted under our own names with its sizes counted, never trusted.
"""

from __future__ import annotations

import contextlib
import lzma
import stat
import tempfile
import zipfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from texprep.errors import InputError, TexprepError
from texprep.ingest.naming import IMAGE_EXTS

ZIP_MAX_MEMBERS = 10_000  # a texture pack has tens of files; a huge directory is hostile
ZIP_MAX_TOTAL = 16 << 30  # bytes extracted from one zip, all members together
ZIP_MAX_RATIO = 200  # uncompressed / compressed: real images compress 1-10x, bombs 1000x
ZIP_TINY = 1 << 20  # members up to this size may have any ratio (a flat mask compresses well)
_CHUNK = 1 << 20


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


def _check_declared(zpath: Path, infos: list[zipfile.ZipInfo], max_bytes: int, max_total: int) -> None:
    """Refuse the archive on what it declares before extracting anything (the counts follow)."""
    if len(infos) > ZIP_MAX_MEMBERS:
        raise InputError(f"zip has {len(infos)} entries, over the limit of {ZIP_MAX_MEMBERS}", zpath)
    total = 0
    for info in infos:
        label = f"{zpath}:{info.filename}"
        if _unsafe_member(info.filename):
            raise InputError(f"unsafe entry name {info.filename!r} (absolute or '..')", zpath)
        if stat.S_ISLNK(info.external_attr >> 16):
            raise InputError("zip entry is a symbolic link; refused", label)
        if info.is_dir() or PurePosixPath(info.filename).suffix.lower() not in IMAGE_EXTS:
            continue
        _check_size(label, info.file_size, info.compress_size, max_bytes)
        total += info.file_size
        if total > max_total:
            raise InputError(f"zip images add up to more than {max_total} bytes uncompressed", zpath)


def _check_size(label: str, size: int, packed: int, max_bytes: int) -> None:
    if size > max_bytes:
        raise InputError(f"zip entry is over {max_bytes} bytes uncompressed", label)
    if size > ZIP_TINY and size > ZIP_MAX_RATIO * max(packed, 1):
        raise InputError(
            f"zip entry expands over {ZIP_MAX_RATIO}x ({size} bytes from {packed}); refused as a zip bomb",
            label,
        )


def header_pixels(head: bytes) -> int | None:
    """Pixel count a PNG or JPEG states in its first bytes (IHDR / SOF), or None if not seen."""
    if head.startswith(b"\x89PNG\r\n\x1a\n") and head[12:16] == b"IHDR" and len(head) >= 24:
        return int.from_bytes(head[16:20], "big") * int.from_bytes(head[20:24], "big")
    pos = 2 if head.startswith(b"\xff\xd8") else len(head)
    while pos + 9 <= len(head) and head[pos] == 0xFF:
        marker = head[pos + 1]
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            return int.from_bytes(head[pos + 5 : pos + 7], "big") * int.from_bytes(head[pos + 7 : pos + 9], "big")
        pos += 1 if marker == 0xFF else 2 + int.from_bytes(head[pos + 2 : pos + 4], "big")
    return None


def _extract(zf: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path, label: str,
             max_bytes: int, budget: list[int]) -> None:
    """Copy one member, counting bytes: declared sizes can lie, the count stops at the caps.

    The image header is checked from the first block, so an image over the pixel limit
    (``max_bytes // 16``) stops after 1 MB instead of after gigabytes.
    """
    written = 0
    with zf.open(info) as src, target.open("wb") as out:
        while block := src.read(_CHUNK):
            if written == 0 and (n := header_pixels(block)) is not None and n > max_bytes // 16:
                raise InputError(f"image header says {n} pixels, over the limit of {max_bytes // 16}", label)
            written += len(block)
            budget[0] -= len(block)
            _check_size(label, written, info.compress_size, max_bytes)
            if budget[0] < 0:
                raise InputError("zip images add up to more than the total extraction limit", label)
            out.write(block)


def _zip_files(zpath: Path, dest: Path, max_bytes: int, max_total: int) -> list[PackFile]:
    try:
        zf = zipfile.ZipFile(zpath)
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise InputError(f"not a readable zip file: {exc}", zpath) from None
    with zf:
        infos = zf.infolist()
        _check_declared(zpath, infos, max_bytes, max_total)  # whole archive, before extracting
        files, budget = [], [max_total]
        for i, info in enumerate(infos):
            member = PurePosixPath(info.filename)
            if info.is_dir() or _skip(member.parts):
                continue
            label = f"{zpath}:{info.filename}"
            if member.suffix.lower() not in IMAGE_EXTS:  # listed but never extracted
                files.append(PackFile(info.filename, Path(), label))
                continue
            target = dest / f"{i:05d}{member.suffix.lower()}"  # our own name: no path from the zip
            try:
                _extract(zf, info, target, label, max_bytes, budget)
            except (zipfile.BadZipFile, OSError, EOFError, RuntimeError, NotImplementedError,
                    ValueError, zlib.error, lzma.LZMAError) as exc:  # encrypted, unsupported, corrupt
                raise InputError(f"cannot extract: {exc}", label) from None
            files.append(PackFile(info.filename, target, label))
    return files


def _inside(path: Path, base: Path) -> bool:
    try:
        real = path.resolve(strict=True)
    except (OSError, RuntimeError):  # dangling link or loop: not a file of the pack anyway
        return True
    return real == base or base in real.parents


def folder_files(root: Path, exclude: Path | None = None) -> list[PackFile]:
    """Every file under ``root`` except hidden ones and those under ``exclude`` (the output).

    A symlink (file or folder) whose target lies outside ``root`` is refused: reading it
    would copy a file from elsewhere on disk into the outputs. Symlinked folders are not walked.
    """
    files = []
    base = root.resolve()
    skip_dir = exclude.resolve() if exclude is not None else None
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if _skip(rel.parts):
            continue
        if p.is_symlink() and not _inside(p, base):
            raise InputError(f"symlink leads outside the pack (to {p.resolve()}); refused", p)
        if skip_dir is not None and (skip_dir == p.resolve() or skip_dir in p.resolve().parents):
            continue  # an output folder inside the pack: its files are ours, not the pack's
        if p.is_file():
            files.append(PackFile(rel.as_posix(), p, str(p)))
    return files


def _as_member(exc: TexprepError, files: list[PackFile]) -> TexprepError:
    """``exc`` about an extracted member, told as "pack.zip:member" instead of its temporary file
    (issue 22, B15); else ``exc`` itself."""
    for f in files:
        temp = str(f.path)
        if f.path != Path() and (exc.path == temp or temp in exc.message):
            path = f.label if exc.path == temp else exc.path
            new = type(exc).__new__(type(exc))
            TexprepError.__init__(new, exc.message.replace(temp, f.label), path)
            return new
    return exc


@contextlib.contextmanager
def open_pack(
    path: str | Path, max_bytes: int, exclude: str | Path | None = None, max_total: int = ZIP_MAX_TOTAL
) -> Iterator[tuple[str, list[PackFile]]]:
    """Yield (kind, files) for a folder or a .zip; a zip's images live in a temp dir meanwhile.

    ``exclude`` (the output folder) is left out of a folder's listing when it lies inside it.
    ``max_bytes`` caps one zip member and ``max_total`` all of them, counted while extracting.
    """
    path = Path(path)
    if path.is_dir():
        yield "dir", folder_files(path, None if exclude is None else Path(exclude))
    elif path.is_file() and zipfile.is_zipfile(path):
        with tempfile.TemporaryDirectory(prefix="texprep-zip-") as tmp:
            files = _zip_files(path, Path(tmp), max_bytes, max_total)
            try:
                yield "zip", files
            except TexprepError as exc:
                relabelled = _as_member(exc, files)
                if relabelled is exc:
                    raise
                raise relabelled from exc
    elif path.exists():
        raise InputError("not a folder or a .zip file", path)
    else:
        raise InputError("no such file or folder", path)
