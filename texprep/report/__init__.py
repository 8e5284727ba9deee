"""`texprep report`: model x UV-method distortion tables, figures and a recommendation.

Picking a method for one mesh is selection: ``texprep.select.best_projection`` (``texprep.best_projection``).
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

from texprep.report.run import SCHEMA_VERSION, build_report, parse_methods, run_report, write_report


def load_schema() -> dict[str, Any]:
    """The JSON Schema report.json follows (schema_version 1)."""
    return json.loads(resources.files("texprep.report").joinpath("schema.json").read_text("utf-8"))


__all__ = [
    "SCHEMA_VERSION",
    "build_report",
    "load_schema",
    "parse_methods",
    "run_report",
    "write_report",
]
