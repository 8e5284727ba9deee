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


def require(module: str, extra: str):
    """Import an optional heavy dependency where it is used, with an error naming the extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise MissingExtra(module, extra) from exc
