"""The ``texprep`` command line: each command parses options and calls one library function."""

from __future__ import annotations

import sys

from texprep.cli import bake_cmd, demo_cmd, ingest_cmd, render_cmd, report_cmd, run_cmd, unwrap_cmd  # noqa: F401  (registers commands)
from texprep.cli.app import app


def main() -> None:
    """Console-script entry point."""
    app(prog_name="texprep")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

__all__ = ["app", "main"]
