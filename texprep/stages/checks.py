"""Option checks shared by stage options: one InputError naming the parameter, never a flag."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from texprep.errors import InputError


def positive(name: str, value: float | None, unit: str = "number") -> None:
    """``value`` is None or a finite number > 0."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if value is not None and not (number and math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive {unit}, got {value!r}")


def positive_int(name: str, value: int | None, unit: str = "whole number") -> None:
    """``value`` is None or an int > 0 (not a bool, not a float)."""
    if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value <= 0):
        raise InputError(f"{name} must be a positive {unit}, got {value!r}")


def finite(name: str, value: float | None) -> None:
    """``value`` is None or a finite number (``true`` is not a number, though True == 1)."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if value is not None and not (number and math.isfinite(value)):
        raise InputError(f"{name} must be a finite number, got {value!r}")


def one_of(name: str, value: Any, choices: tuple[Any, ...]) -> None:
    # True == 1 and False == 0: a bool is one of int choices only if a bool is listed
    mistaken = isinstance(value, bool) and not any(isinstance(c, bool) for c in choices)
    if mistaken or value not in choices:
        raise InputError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")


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
