"""Errors the CLI turns into one line and an exit code (no traceback unless --debug)."""

from __future__ import annotations

from pathlib import Path


class TexprepError(Exception):
    """A user-facing failure: ``str()`` is one line that names the file and the problem."""

    exit_code = 1

    def __init__(self, message: str, path: str | Path | None = None) -> None:
        self.message = " ".join(str(message).split())  # always one line
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {self.message}" if self.path else self.message)


class InputError(TexprepError):
    """Bad input (missing file, unreadable image, ambiguous pack, degenerate mesh): exit 2."""

    exit_code = 2


class NativeCrash(TexprepError):
    """A native library (xatlas) died in its child process."""

    exit_code = 3


class MissingExtra(TexprepError):
    """An optional dependency is not installed; names the pip extra that brings it."""

    exit_code = 1

    def __init__(self, module: str, extra: str) -> None:
        super().__init__(f"this needs the '{module}' package: pip install 'texprep[{extra}]'")


def kind_of(path: str | Path) -> str:
    """What is at ``path``, for an error that says what it is instead of what it is not:
    "a folder", "a FIFO (named pipe)", "a symlink to nothing", "a symlink loop", ..."""
    import errno
    import os
    import stat

    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "a symlink to nothing" if os.path.islink(path) else "missing"
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a symlink loop"
        if exc.errno == errno.ENOTDIR:
            return "under a file, not a folder"
        return f"unreadable ({exc.strerror})"
    kinds = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
             (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISREG, "a file"))
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def require(module: str, extra: str):
    """Import an optional heavy dependency where it is used, with an error naming the extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise MissingExtra(module, extra) from exc


def one_line(exc: BaseException) -> str:
    """An exception as the one line texprep shows everywhere (the CLI, run.json, the viewer): a
    TexprepError's own text (it names the file), an OSError's file and reason (the environment,
    not a bug), else ``internal: Type: text``."""
    if isinstance(exc, TexprepError):
        return str(exc)
    if isinstance(exc, OSError):
        reason = exc.strerror or " ".join(str(exc).split())
        return f"{exc.filename}: {reason}" if exc.filename else reason
    text = " ".join(str(exc).split())  # one line even for a multi-line message
    return f"internal: {type(exc).__name__}{': ' + text if text else ''}"
