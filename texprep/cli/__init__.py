"""The ``texprep`` command line: each command parses options and calls one library function."""

from __future__ import annotations

import sys

from texprep.cli import bake_cmd, demo_cmd, ingest_cmd, render_cmd, report_cmd, run_cmd, unwrap_cmd  # noqa: F401  (registers commands)
from texprep.cli.app import app


def small_pages() -> None:
    """Turn off numpy's madvise(MADV_HUGEPAGE) for this process unless NUMPY_MADVISE_HUGEPAGE is set.

    A command's big arrays live for one step each: first touching a huge page makes the kernel
    zero all 2 MB of it, about 1 s of system time in the unwrap of 1.1M triangles, 0.1 s in
    the bake of max-planck (docs/loading.md).
    """
    import os

    import numpy as np

    setter = getattr(getattr(getattr(np, "_core", None), "multiarray", None), "_set_madvise_hugepage", None)
    if setter is not None and os.environ.get("NUMPY_MADVISE_HUGEPAGE") is None:
        setter(False)


def main() -> None:
    """Console-script entry point."""
    small_pages()
    app(prog_name="texprep")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

__all__ = ["app", "main", "small_pages"]
