"""One conversion to JSON-ready data, for run records, metrics files, reports and options."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any


def plain(value: Any) -> Any:
    """``value`` as JSON types: dataclasses and mappings to dicts (str keys), sequences and numpy
    arrays to lists, numpy scalars to numbers, paths to str, NaN and infinities to null."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping) or (hasattr(value, "items") and callable(value.items)):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):  # numpy is not imported here
        return plain(value.tolist())
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None  # JSON has no inf / nan
    if hasattr(value, "__fspath__"):
        return str(value)
    return str(value)
