"""Value checks shared by options (stages', projections'): one InputError naming the parameter, never a flag."""

from __future__ import annotations

import math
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
