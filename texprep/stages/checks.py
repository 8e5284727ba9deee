"""Checks of stage options and inputs beyond single values (those are texprep.checks)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from texprep.errors import InputError


def exactly_one(**named: Any) -> None:
    """Exactly one of the keywords is set (e.g. a model ``path`` or a ``sample``)."""
    given = [k for k, v in named.items() if v is not None]
    if len(given) != 1:
        names = " or ".join(named)
        raise InputError(f"give {names} (exactly one), got {', '.join(given) if given else 'neither'}")


def need_mesh(asset: Any, stage: str) -> None:
    """A stage that works on a mesh needs a stage before it (``load``) that made one."""
    if asset is None:
        raise InputError(f"stage {stage} needs a model: put a load stage before it")


def as_path(options: Any, name: str) -> None:
    """A str given for a path option (options built directly, not through the registry) as a Path."""
    value = getattr(options, name)
    if isinstance(value, str):
        object.__setattr__(options, name, Path(value))
