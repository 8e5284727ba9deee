"""Which outputs texprep may replace: its own (proven by a record), never an input or a user's file.

A folder texprep wrote holds ``.texprep-output.json`` (schema, command, version, and the sha256
of every file it wrote). A .glb texprep wrote carries ``asset.extras.texprep`` (command, version,
and the sha256 of the whole file with that hash zeroed). ``check_output_file`` and
``check_output_dir`` run before any work: they refuse, in one line naming the path, an output
that is an input, sits under a file, cannot be written, or is not texprep's own earlier output
of that command (unless ``overwrite``; even then a folder's foreign files are never deleted).
See docs/safety.md.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
import struct
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from texprep.atomic import MARKER, PROBE, os_error, read_marker, recover
from texprep.errors import InputError
from texprep.image_record import image_record

RECORD = ".texprep-output.json"
RECORD_SCHEMA = "texprep.output/1"
GLB_HASH_KEY = "sha256"
ZERO_HASH = "0" * 64


# --- hashing ----------------------------------------------------------------------------------


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _walk(folder: Path) -> Iterable[tuple[str, Path]]:
    """(posix relative path, path) of every non-folder entry under ``folder``, sorted."""
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        for name in sorted(files):
            path = Path(root) / name
            yield path.relative_to(folder).as_posix(), path
        for name in list(dirs):  # a symlink to a folder is an entry, not a folder to enter
            if (Path(root) / name).is_symlink():
                dirs.remove(name)
                path = Path(root) / name
                yield path.relative_to(folder).as_posix(), path


# --- folder records ---------------------------------------------------------------------------


def write_record(folder: str | Path, command: str, **extra: Any) -> dict[str, Any]:
    """Record every file now in ``folder`` (a staging folder about to be swapped in) as ours."""
    from texprep import __version__

    folder = Path(folder)
    files = {rel: sha256_file(p) for rel, p in _walk(folder) if rel not in (RECORD, MARKER)}
    record = {"schema": RECORD_SCHEMA, "command": command, "version": __version__,
              "id": secrets.token_hex(8), "files": files, **extra}
    (folder / RECORD).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n", "utf-8")
    return record


def read_record(folder: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / RECORD).read_text("utf-8"))
    except (OSError, ValueError):
        return None
    ok = isinstance(data, dict) and data.get("schema") == RECORD_SCHEMA and isinstance(data.get("files"), dict)
    return data if ok else None


def _legacy_ingest_record(folder: Path) -> dict[str, Any] | None:
    """An ingest output from before records: its material.json lists every map with its sha256."""
    try:
        data = json.loads((folder / "material.json").read_text("utf-8"))
        files = {e["file"]: e["sha256"] for e in data["maps"].values()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if not str(data.get("format", "")).startswith("texprep.material/"):
        return None
    return {"command": "ingest", "files": files, "unhashed": {"material.json"}}


def _foreign(folder: Path, command: str, overwrite: bool) -> tuple[Path, str] | None:
    """The first entry that forbids replacing ``folder`` whole, with why; None if none does."""
    record = read_record(folder)
    if record is None and command == "ingest":
        record = _legacy_ingest_record(folder)
    files: dict[str, str] = (record or {}).get("files", {})
    unhashed: set[str] = (record or {}).get("unhashed", set())
    staged = read_marker(folder)  # a swap that died before removing its marker: ours
    for rel, path in _walk(folder):
        if rel == MARKER and staged is not None:
            continue
        if record is None:
            return path, "foreign"
        if rel == RECORD or rel in unhashed:
            continue
        if rel not in files or path.is_symlink() or not path.is_file():  # a fifo would block hashing
            return path, "foreign"
        if not overwrite and sha256_file(path) != files[rel]:
            return path, "edited"
    if record is not None and record.get("command") != command and not overwrite:
        return folder / RECORD, f"command:{record.get('command')}"
    return None


# --- pre-flight -------------------------------------------------------------------------------


def _existing_ancestor(path: Path) -> Path:
    for parent in path.parents:
        try:
            os.stat(parent)
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise os_error(exc, parent, "cannot use the output's folder") from exc
        return parent
    return Path(".")  # pragma: no cover - a relative path's last parent is "."


def preflight(target: str | Path, *, folder: bool) -> None:
    """Fail now, not after the work: the target's kind, its parents, name lengths, writability."""
    target = Path(target)
    try:
        st = os.stat(target)  # follows symlinks: a loop raises ELOOP here
        exists = True
    except NotADirectoryError:  # a parent is a file: named by the ancestor check below
        exists = False
    except FileNotFoundError:
        exists = os.path.lexists(target)
        if exists:
            raise InputError("is a symlink to nothing; remove it or pick another output", target) from None
    except OSError as exc:
        raise os_error(exc, target, "cannot use the output") from exc
    if exists:
        import stat

        if folder and os.path.islink(target):
            raise InputError("output folder is a symlink; give the folder it points to", target)
        if folder and not stat.S_ISDIR(st.st_mode):
            raise InputError("output must be a folder, not a file", target)
        if not folder and stat.S_ISDIR(st.st_mode):
            raise InputError("output must be a file, not a folder", target)
    base = _existing_ancestor(target)
    if not base.is_dir():
        raise InputError("the output's parent is a file, not a folder", base)
    try:
        limit = os.pathconf(base, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    rel = target.relative_to(base) if target.is_relative_to(base) else Path(target.name)
    for part in rel.parts:
        if len(os.fsencode(part)) > limit:
            raise InputError(f"file name too long ({len(os.fsencode(part))} bytes, the limit is {limit})", target)
    probe = base / f"{PROBE}{os.getpid()}-{secrets.token_hex(4)}"  # the pid: sweeps spare live runs' probes
    try:
        os.mkdir(probe)  # can we create entries there at all (read-only, permissions)?
    except OSError as exc:
        raise os_error(exc, target) from exc
    with contextlib.suppress(FileNotFoundError):  # the mkdir proved it; a sweep may have taken it
        os.rmdir(probe)


def _same(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)  # hard links and symlinks too
    except OSError:
        return a.resolve() == b.resolve()


def _inside(child: Path, folder: Path) -> bool:
    try:
        c, f = child.resolve(), folder.resolve()
    except (OSError, RuntimeError):
        return False
    return c == f or f in c.parents


# --- files --------------------------------------------------------------------------------------


def glb_record(path: Path) -> tuple[dict[str, Any], bool] | None:
    """``(asset.extras.texprep, unedited)`` of a .glb texprep wrote, else None."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(20)
            if len(head) < 20 or head[:4] != b"glTF":
                return None
            json_len, kind = struct.unpack_from("<II", head, 12)
            if kind != 0x4E4F534A or json_len > 64 << 20:
                return None
            js = fh.read(json_len)
        doc = json.loads(js.decode("utf-8"))
        asset = doc.get("asset", {})
        rec = asset.get("extras", {}).get("texprep")
    except (OSError, ValueError, AttributeError):
        return None
    if not str(asset.get("generator", "")).startswith("texprep") or not isinstance(rec, dict):
        return None
    digest = rec.get(GLB_HASH_KEY)
    if not isinstance(digest, str) or len(digest) != 64:
        return rec, False
    return rec, glb_digest(path, digest) == digest


def glb_digest(path: Path, digest: str) -> str:
    """sha256 of the file at ``path`` with its recorded hash text replaced by zeros (streamed)."""
    needle = f'"{GLB_HASH_KEY}":"{digest}"'.encode()
    with open(path, "rb") as fh:
        head = fh.read(20)
        json_len = struct.unpack_from("<I", head, 12)[0]
        js = fh.read(json_len)  # the hash is in the JSON chunk; the BIN chunk is hashed as it is
        if js.count(needle) != 1:
            return ""
        h = hashlib.sha256(head + js.replace(needle, f'"{GLB_HASH_KEY}":"{ZERO_HASH}"'.encode()))
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_output_file(target: str | Path, command: str, *, inputs: Iterable[str | Path] = (), overwrite: bool = False) -> None:
    """Refuse ``target`` unless it is new, texprep's own ``command`` output, or ``overwrite``."""
    target = Path(target)
    preflight(target, folder=False)
    recover(target)
    if not target.exists():
        return
    for src in inputs:
        if Path(src).exists() and _same(target, Path(src)):
            raise InputError("output would write over an input (texprep never does); pick another -o", target)
    if overwrite:
        return
    owned = glb_record(target) if target.suffix.lower() == ".glb" else image_record(target)  # a stamped PNG/WebP
    if owned is None:
        raise InputError("output exists and texprep did not write it; pass --overwrite to replace it, or pick another -o", target)
    rec, intact = owned
    if not intact:
        raise InputError("output was changed since texprep wrote it; pass --overwrite to replace it", target)
    if rec.get("command") != command:
        raise InputError(f"output is texprep's {rec.get('command')} output, not {command}'s; pass --overwrite to replace it", target)


def check_output_dir(
    target: str | Path, command: str, *, inputs: Iterable[str | Path] = (), overwrite: bool = False,
    utf8: bool = False,
) -> None:
    """Refuse a folder ``target`` that holds anything texprep did not write (or, without
    ``overwrite``, files edited since or another command's output), or that holds an input.

    ``utf8``: the files are written by a library that takes UTF-8 paths only (the image writer);
    staging happens beside ``target``, so its parent's path must be valid UTF-8.
    """
    target = Path(target)
    if utf8:
        try:
            os.path.abspath(target.parent).encode("utf-8")
        except UnicodeEncodeError:
            raise InputError("the folder's path is not valid UTF-8, which the image writer needs; "
                             "rename it or pick another -o", target.parent) from None
    preflight(target, folder=True)
    recover(target)
    for src in inputs:
        if Path(src).exists() and _inside(Path(src), target):
            raise InputError(f"output folder would replace an input ({src}); pick another -o", target)
    if target.is_dir() and _inside(Path(os.curdir), target):  # swapping it would pull the cwd away
        raise InputError("output folder is (or contains) the current folder and would be replaced whole; "
                         "pick a subfolder with -o", target)
    if not target.is_dir():
        return
    try:
        found = _foreign(target, command, overwrite)
    except OSError as exc:
        raise os_error(exc, exc.filename or target, "cannot read the output folder") from exc
    if found is None:
        return
    path, why = found
    if why == "foreign":
        raise InputError(f"texprep did not write this file, so {target} is not a texprep {command} output "
                         "and is not replaced (texprep never deletes files it did not write); pick another -o", path)
    if why == "edited":
        raise InputError(f"changed since texprep wrote it, so {target} is not replaced; "
                         "pass --overwrite to replace it, or pick another -o", path)
    raise InputError(f"is texprep's {why.split(':', 1)[1]} output, not a {command} output; "
                     "pass --overwrite to replace it, or pick another -o", target)


# --- a stage list's outputs (the batch road and the Python API) ---------------------------------

CACHE_MARK = ".texprep-cache.json"  # in a cache folder texprep made: proves it texprep's own
GLB_WRITERS = ("export.glb", "export.web", "bake.transfer")  # stamps of the stages that write a .glb: a rerun may replace them
FOREIGN = "exists and was not written by texprep; pass --overwrite"


def _links_on_the_way(path: Path, root: Path | None) -> Path | None:
    """The first symlink among ``path`` and its parents inside ``root`` (only ``path`` without one)."""
    here = Path(os.path.abspath(path))
    top = None if root is None else Path(os.path.abspath(root))
    while True:
        if os.path.islink(here):
            return here
        if top is None or here == top or top not in here.parents:
            return None
        here = here.parent


def check_outputs(
    paths: Iterable[str | Path], *, inputs: Iterable[str | Path] = (), overwrite: bool = False,
    owned: Any = None, root: str | Path | None = None,
) -> None:
    """Refuse, before any stage runs, an output path that is (or lies inside) an input, goes
    through a symlink (below ``root``, the output folder; the link itself always), or holds a
    file texprep cannot prove it wrote: a .glb with an intact export.glb stamp, or a file whose
    sha256 ``owned`` (path -> sha256, from the run record) lists. ``overwrite`` replaces the
    last kind only; inputs and symlinks are refused even then."""
    owned = owned or {}
    sources = [Path(os.path.realpath(s)) for s in inputs]
    for raw in paths:
        path = Path(raw)
        link = _links_on_the_way(path, root)
        if link is not None:
            raise InputError("is a symlink; texprep never writes through one (remove it or pick another -o)", link)
        real = Path(os.path.realpath(path))
        for src in sources:
            if real == src or src in real.parents:
                what = "an input" if real == src else f"inside an input folder ({src})"
                raise InputError(f"output would be {what}; texprep never writes over its inputs", path)
        try:
            st = os.lstat(path)
        except FileNotFoundError:
            continue
        except NotADirectoryError:
            raise InputError("the output's parent is a file, not a folder", path) from None
        except OSError as exc:
            raise os_error(exc, path, "cannot use the output") from exc
        import stat

        if stat.S_ISDIR(st.st_mode):
            raise InputError("output must be a file, but a folder is there", path)
        if overwrite:
            continue
        if not stat.S_ISREG(st.st_mode):
            raise InputError(FOREIGN, path)
        key = os.path.abspath(path)
        if key in owned:
            try:
                if sha256_file(path) == owned[key]:
                    continue
            except OSError:
                pass
            raise InputError("was changed since texprep wrote it; pass --overwrite", path)
        rec = glb_record(path) if path.suffix.lower() == ".glb" else None
        if rec is not None and rec[1] and rec[0].get("command") in GLB_WRITERS:
            continue
        raise InputError(FOREIGN, path)


def check_cache_dir(folder: str | Path, *, default: bool, mark: bool = True) -> None:
    """The cache folder is texprep's own: new or empty (then, with ``mark``, made and marked
    now), marked, or, when it is the default ``out/.texprep-cache``, one texprep made before
    marks existed."""
    folder = Path(folder)
    if os.path.islink(folder):
        raise InputError("the cache folder is a symlink; give the folder it points to", folder)
    if (folder / CACHE_MARK).is_file():
        return
    try:
        entries = list(folder.iterdir()) if folder.exists() else []
    except NotADirectoryError:
        raise InputError("the cache folder must be a folder, not a file", folder) from None
    except OSError as exc:
        raise os_error(exc, folder, "cannot use the cache folder") from exc
    if entries and not default:
        raise InputError("is not a texprep cache folder (it has no .texprep-cache.json and is not empty); "
                         "texprep keeps its cache in a folder of its own: pick a new or empty one", folder)
    if not mark:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / CACHE_MARK).write_text(json.dumps({"schema": "texprep.cache/1"}) + "\n", "utf-8")
    except OSError as exc:
        raise os_error(exc, folder, "cannot make the cache folder") from exc


__all__ = ["RECORD", "check_cache_dir", "check_output_dir", "check_output_file", "check_outputs", "glb_record",
           "preflight", "read_record", "write_record"]
