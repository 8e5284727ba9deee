"""The one place that knows how to write safely: stage beside the target, then rename or swap.

Every output is built in a sibling staging folder ``.texprep-<id>.tmp`` holding a marker file
(``.texprep-staging.json``: schema, id, target name, role, locked with flock while its run lives).
A file is renamed out of it over the target; a folder is swapped with the target in one
``renameat2(RENAME_EXCHANGE)`` (or two renames, the old one kept as ``.texprep-<id>.old`` with a
marker, when the file system cannot exchange). ``recover(target)`` runs before every write: it
restores a target a killed run left missing and removes that run's staging leftovers, which it
recognises by their marker, never by name alone. OSErrors become one-line ``InputError``s that
name the user's target, not the staging path. See docs/safety.md.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import secrets
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from texprep.errors import InputError, TexprepError

MARKER = ".texprep-staging.json"
MARKER_SCHEMA = "texprep.staging/1"
PREFIX = ".texprep-"
PROBE = ".texprep-probe-"  # ownership.preflight's empty test folder

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows: a leftover is then judged by pid only
    fcntl = None  # type: ignore[assignment]


# --- errors -----------------------------------------------------------------------------------

_CAUSE = {
    errno.ENOSPC: "no space left on the device",
    errno.EROFS: "the file system is read-only",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EISDIR: "it is a folder, not a file",
    errno.ENOTDIR: "a parent of it is a file, not a folder",
    errno.ELOOP: "too many levels of symbolic links (a symlink loop)",
    errno.ENAMETOOLONG: "the file name is too long",
    errno.EDQUOT: "disk quota exceeded",
    errno.EEXIST: "it already exists",
    errno.ENOTEMPTY: "the folder is not empty",
    errno.EXDEV: "it is on another file system than its staging folder",
}


def os_error(exc: OSError, target: str | Path, doing: str = "cannot write") -> InputError:
    """An OSError met while writing ``target``, as one line naming ``target`` (exit 2).

    The wording names the real problem (issue 22, B18): a parent that is a file (mkdir says
    "File exists", open says ENOTDIR), a dangling symlink at the target (EEXIST), a symlink loop.
    """
    if exc.errno in (errno.EEXIST, errno.ENOTDIR):
        parent = file_parent(target)
        if parent is not None:
            return InputError(f"{doing}: {parent} is a file, not a folder", target)
        if exc.errno == errno.EEXIST and os.path.islink(target) and not os.path.exists(target):
            return InputError(f"{doing}: it is a symlink to nothing; remove it or pick another output", target)
    cause = _CAUSE.get(exc.errno or -1) or exc.strerror or str(exc)
    return InputError(f"{doing}: {cause}", target)


def file_parent(target: str | Path) -> Path | None:
    """The nearest existing parent of ``target`` that is not a folder (a file, a dangling link)."""
    for parent in Path(target).parents:  # as the user wrote it
        if os.path.lexists(parent):
            return None if os.path.isdir(parent) else parent
    return None


def _unicode_error(target: Path) -> InputError:
    return InputError("a file name is not valid UTF-8 (the image writer needs UTF-8 names); rename it", target)


_WRITE_FAULTS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS}


def _translate(exc: BaseException, target: Path, staging: Path | None) -> BaseException:
    """The error to raise for a failure inside a write of ``target`` (staging paths hidden)."""
    if isinstance(exc, OSError):
        name = exc.filename if isinstance(exc.filename, str) else None
        dest = exc.filename2 if isinstance(exc.filename2, str) else None
        # copyfile names the source first even when the write failed: a staged destination
        # or a write-only fault (full disk, quota, file size limit) is about the output
        ours = (dest is not None and staging is not None and dest.startswith(str(staging))) or exc.errno in _WRITE_FAULTS
        if name and not ours and staging is not None and not name.startswith(str(staging)) and os.path.abspath(name) != os.path.abspath(target):
            return os_error(exc, name, "cannot access")  # e.g. a source file, not the output
        return os_error(exc, target)
    if isinstance(exc, UnicodeEncodeError):
        return _unicode_error(target)
    if isinstance(exc, TexprepError) and staging is not None and exc.path and exc.path.startswith(str(staging)):
        # a writer failed on, or read back a broken, staged file: name the user's target, and
        # say "disk full" when it is (some image writers do not report ENOSPC themselves)
        if disk_full(target.parent):
            return os_error(OSError(errno.ENOSPC, "full"), target)
        said = exc.message.startswith("cannot write: ")  # a nested writer's own os_error line
        return InputError(exc.message if said else f"cannot write: {exc.message}", target)
    return exc


def disk_full(folder: Path) -> bool:
    """Under 64 KiB or no inode left for an unprivileged writer in ``folder``'s file system."""
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):
        return False
    return st.f_bavail * st.f_frsize < 64 * 1024 or (st.f_files > 0 and st.f_favail == 0)


# --- markers ------------------------------------------------------------------------------------


class _Marker:
    """The marker file in a staging folder, kept flock-ed while the run that made it lives."""

    def __init__(self, folder: Path, *, target: str, role: str, ident: str) -> None:
        self.path = folder / MARKER
        body = {"schema": MARKER_SCHEMA, "id": ident, "target": target, "role": role, "pid": os.getpid()}
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # never wait: held means a live run
            except OSError:
                os.close(fd)
                raise
        try:
            os.write(fd, json.dumps(body).encode("utf-8"))
        except OSError:
            os.close(fd)
            raise
        self.fd: int | None = fd

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def read_marker(folder: Path) -> dict | None:
    """The marker of a staging folder (or of a target a swap has just filled), else None."""
    try:
        with open(folder / MARKER, "rb") as fh:
            data = json.loads(fh.read(4096).decode("utf-8"))
    except (OSError, ValueError):
        return None
    ok = isinstance(data, dict) and data.get("schema") == MARKER_SCHEMA and isinstance(data.get("target"), str)
    return data if ok else None


def _alive(folder: Path, marker: dict) -> bool:
    """Whether the run that wrote ``marker`` still holds it (flock), i.e. is not a killed run."""
    if fcntl is None:  # pragma: no cover
        pid = marker.get("pid")
        if not isinstance(pid, int):
            return False
        try:
            os.kill(pid, 0)
        except OSError:
            return False
        return True
    try:
        fd = os.open(folder / MARKER, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)
    return False


# --- folders ----------------------------------------------------------------------------------


def _ident(path: Path) -> str | None:
    """The id in a staging name ``.texprep-<id>.tmp`` / ``.texprep-<id>.old``, else None."""
    name = path.name
    for suffix in (".tmp", ".old"):
        if name.startswith(PREFIX) and name.endswith(suffix) and len(name) > len(PREFIX) + len(suffix):
            return name[len(PREFIX) : -len(suffix)]
    return None


def _new_staging(parent: Path, suffix: str = ".tmp") -> tuple[Path, str]:
    for _ in range(100):
        ident = secrets.token_hex(6)
        path = parent / f"{PREFIX}{ident}{suffix}"
        try:
            os.mkdir(path, 0o777)  # the umask applies: normal permissions, not mkdtemp's 0700
        except FileExistsError:
            continue
        return path, ident
    raise FileExistsError(errno.EEXIST, "no free staging name", str(parent))  # pragma: no cover


def _remove_tree(path: Path) -> None:
    """Delete a staging or old folder, its marker last, so a kill midway leaves it recognisable."""
    if path.is_symlink() or not path.is_dir():
        path.unlink(missing_ok=True)
        return
    for child in list(path.iterdir()):
        if child.name == MARKER:
            continue
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()
    (path / MARKER).unlink(missing_ok=True)
    path.rmdir()


def _discard(path: Path, target: str) -> None:
    """Mark ``path`` as texprep's to delete (if it is not marked yet), then delete it."""
    marker = None
    if read_marker(path) is None and path.is_dir() and not path.is_symlink():
        with contextlib.suppress(OSError):  # a full disk: the target's own marker still proves it
            marker = _Marker(path, target=target, role="discard", ident=_ident(path) or "")
    try:
        _remove_tree(path)
    finally:
        if marker is not None:
            marker.close()


def _staging_entries(parent: Path) -> list[Path]:
    try:
        with os.scandir(parent) as it:
            entries = [Path(e.path) for e in it if e.name.startswith(PREFIX) and e.is_dir(follow_symlinks=False)]
    except OSError:
        return []
    for probe in (p for p in entries if p.name.startswith(PROBE) and not _probe_alive(p.name)):
        with contextlib.suppress(OSError):  # a killed pre-flight's probe
            probe.rmdir()  # only ever succeeds on an empty folder: nothing can be lost
    return [p for p in entries if _ident(p) is not None]


def _probe_alive(name: str) -> bool:
    """Whether the pre-flight that made probe ``name`` (``.texprep-probe-<pid>-<hex>``) still runs."""
    pid = name[len(PROBE):].split("-", 1)[0]
    if not pid.isdigit():
        return False  # an older probe without a pid: removable as before
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # someone else's live process
    return True


def recover(target: str | Path) -> None:
    """Undo what a killed run left for ``target``: restore a missing target, delete its leftovers.

    Only entries proven texprep's are touched: a staging folder whose marker names ``target``,
    or an unmarked ``.texprep-<id>.*`` whose id the marker in ``target`` (or a marked sibling)
    names. A leftover whose run still holds its marker's lock is left alone (a parallel run).
    """
    target = Path(os.path.abspath(target))
    parent, name = target.parent, target.name
    if not parent.is_dir():
        return
    own = read_marker(target) if target.is_dir() and not target.is_symlink() else None
    if own is not None and own.get("target") != name:
        own = None  # a marker copied in from elsewhere proves nothing here
    if own is not None and _alive(target, own):
        return  # a live run is swapping this target right now
    entries = _staging_entries(parent)
    marked = {p: m for p in entries if (m := read_marker(p)) is not None and m.get("target") == name}
    if any(_alive(p, m) for p, m in marked.items()):
        return  # a live run works on this target: leave its staging alone
    ids = {m.get("id") for m in marked.values()} | ({own.get("id")} if own else set())
    ids.discard(None)
    ids.discard("")
    ours = set(marked) | {p for p in entries if p not in marked and read_marker(p) is None and _ident(p) in ids}
    try:
        if not os.path.lexists(target):
            olds = [p for p in ours if (marked.get(p) or {}).get("role") == "old" or (p not in marked and p.name.endswith(".old"))]
            if olds:  # a run died between its two renames: put the previous output back first
                old = olds[0]
                os.rename(old, target)
                (target / MARKER).unlink(missing_ok=True)
                ours.discard(old)
        for path in sorted(ours):
            _discard(path, name)
        if own is not None:
            (target / MARKER).unlink(missing_ok=True)
    except OSError as exc:
        raise os_error(exc, target, "cannot clean up what an interrupted run left") from exc


def _make_parents(target: Path) -> list[Path]:
    """Create target's missing parent folders; return them (deepest first) for cleanup."""
    missing = [p for p in [target.parent, *target.parent.parents] if not os.path.lexists(p)]
    target.parent.mkdir(parents=True, exist_ok=True)
    return missing


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:  # deepest first; stops mattering once one is not empty
        with contextlib.suppress(OSError):
            folder.rmdir()


_libc = None


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders atomically (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    global _libc
    if not sys.platform.startswith("linux"):
        return False
    try:
        if _libc is None:
            _libc = ctypes.CDLL(None, use_errno=True)
        fn = _libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False  # this file system cannot exchange: two renames and a marked old folder
    raise OSError(err, os.strerror(err), str(b))


def _swap_in(staging: Path, target: Path, ident: str) -> None:
    """Put the finished ``staging`` folder at ``target``; delete the previous target, if any."""
    name = target.name
    old: Path | None = None
    if not os.path.lexists(target):
        os.rename(staging, target)  # a folder that appears meanwhile fails it (ENOTEMPTY): never replaced unchecked
    elif _exchange(staging, target):
        old = staging  # staging now holds the previous output
    else:
        old = target.with_name(f"{PREFIX}{ident}.old")
        os.rename(target, old)
        marker = None
        try:
            marker = _Marker(old, target=name, role="old", ident=ident)  # restorable if we die now
            os.rename(staging, target)
        except BaseException:
            (old / MARKER).unlink(missing_ok=True)
            os.rename(old, target)
            raise
        finally:
            if marker is not None:
                marker.close()
    try:
        if old is not None:
            _discard(old, name)
    except OSError:
        return  # the new output is in place; the marker left inside it lets the next run finish
    (target / MARKER).unlink(missing_ok=True)


@contextlib.contextmanager
def _staged(target: Path, work: Path, role: str) -> Iterator[tuple[Path, str]]:
    """A marked staging folder beside ``work``; on failure it and the parents made go again.

    Errors are translated to name the user's ``target``, never the staging path.
    """
    staging = None
    created: list[Path] = []
    marker = None
    try:
        recover(work)
        created = _make_parents(work)
        staging, ident = _new_staging(work.parent)
        marker = _Marker(staging, target=work.name, role=role, ident=ident)
        yield staging, ident
    except BaseException as exc:
        new = _translate(exc, target, staging)  # before cleanup: a full disk is still full
        if marker is not None:
            marker.close()  # the lock goes first, so the folder can be removed
        if staging is not None and os.path.lexists(staging):
            with contextlib.suppress(OSError):
                _remove_tree(staging)
        _remove_empty(created)
        if new is exc:
            raise
        raise new from exc
    finally:
        if marker is not None:
            marker.close()


@contextlib.contextmanager
def atomic_dir(target: str | Path, *, verify: Callable[[], None] | None = None) -> Iterator[Path]:
    """Yield an empty staging folder beside ``target``; swap it in for ``target`` on success.

    The caller decides whether ``target`` may be replaced (texprep/ownership.py) and may pass
    ``verify``, run again just before the swap (a user may have added a file during a long run);
    this only makes the replacement whole or nothing. Failures leave ``target`` as it was.
    """
    target = Path(target)
    work = Path(os.path.abspath(target))  # "." or "x/.." have no usable name; errors show target
    if work.is_symlink():
        raise InputError("output folder is a symlink; give the folder it points to", target)
    if os.path.lexists(work) and not work.is_dir():
        raise InputError("output must be a folder, not a file", target)
    with _staged(target, work, "new") as (staging, ident):
        yield staging
        if verify is not None:
            verify()
        _swap_in(staging, work, ident)


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a staged path for ``target`` (an empty file); rename it over ``target`` on success."""
    target = Path(target)
    work = Path(os.path.abspath(target))
    if work.is_dir():
        raise InputError("output must be a file, not a folder", target)
    with _staged(target, work, "file") as (staging, _ident):
        tmp = staging / work.name
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))  # umask: 0644, not 0600
        yield tmp
        os.replace(tmp, work)
        _remove_tree(staging)


@contextlib.contextmanager
def atomic_files(targets: list[str | Path]) -> Iterator[list[Path]]:
    """Yield one staged path per target (all in one folder); on success move every one in, each
    replacing its target: a multi-file output (a turntable's frames) whole or not at all.

    A failure while the files are written (a full disk) leaves every target as it was; one while
    they are moved in takes back those moved so far and restores what they replaced. The caller
    decides whether the targets may be replaced (texprep/ownership.py).
    """
    shown = [Path(t) for t in targets]
    works = [Path(os.path.abspath(t)) for t in shown]
    if not works or len({w.parent for w in works}) != 1 or len(set(works)) != len(works):
        raise ValueError("atomic_files takes distinct targets in one folder")
    for w, t in zip(works, shown, strict=True):
        if w.is_dir():
            raise InputError("output must be a file, not a folder", t)
    for w in works[1:]:
        recover(w)
    with _staged(shown[0], works[0], "files") as (staging, _ident):
        tmps = [staging / f"{i:05d}.new" for i in range(len(works))]  # fixed-length names: any target name fits
        for tmp in tmps:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        yield tmps
        _move_in(tmps, works, staging)
        _remove_tree(staging)


def _move_in(tmps: list[Path], works: list[Path], staging: Path) -> None:
    moved: list[Path] = []
    kept: list[tuple[Path, Path]] = []  # (the replaced file, now in staging; its target)
    try:
        for i, (tmp, work) in enumerate(zip(tmps, works, strict=True)):
            if os.path.lexists(work):
                old = staging / f"{i:05d}.old"
                os.rename(work, old)
                kept.append((old, work))
            os.rename(tmp, work)
            moved.append(work)
    except BaseException:
        for work in moved:
            with contextlib.suppress(OSError):
                os.unlink(work)
        for old, work in kept:
            with contextlib.suppress(OSError):
                os.rename(old, work)
        raise


def write_bytes(target: str | Path, data: bytes) -> Path:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return Path(target)


def write_text(target: str | Path, text: str) -> Path:
    return write_bytes(target, text.encode("utf-8"))
