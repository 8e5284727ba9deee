"""The ``texprep`` command line: each command parses options and calls one library function."""

from __future__ import annotations

import sys

from texprep.cli import (  # noqa: F401  (registers commands)
    bake_cmd,
    demo_cmd,
    ingest_cmd,
    optimize_cmd,
    render_cmd,
    report_cmd,
    run_cmd,
    transfer_cmd,
    unwrap_cmd,
    view_cmd,
)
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


def keep_freed_memory() -> None:
    """glibc only: serve arrays up to 32 MB from memory this process freed, not fresh mappings.

    By default every big temporary is a new mmap whose pages the kernel must fault in and zero
    (72k faults, 0.1-0.15 s of system time per summary measure of 1.1M triangles); freed heap is
    kept up to 1 GB. Peak memory: about the same in the unwrap, 20-40 MB more in the bake
    (measured, docs/loading.md; a higher threshold gained nothing). Skipped when the user set
    glibc's own MALLOC_MMAP_THRESHOLD_ or MALLOC_TRIM_THRESHOLD_.
    """
    import os

    if sys.platform != "linux" or {"MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"} & set(os.environ):
        return
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc
        return
    m_trim_threshold, m_mmap_threshold = -1, -3  # malloc.h
    mallopt(m_mmap_threshold, 32 << 20)  # glibc's dynamic threshold stops here by default too
    mallopt(m_trim_threshold, 1 << 30)


UNUSED_NUMPY = ("numpy.testing", "numpy.f2py")  # loaded on first use (np.unique loads ma, scipy random)


def defer_unused_numpy() -> None:
    """Make numpy's lazy submodules that no command needs at start-up load on first use instead.

    scipy's import (array_api_compat's clone of numpy) asks numpy for every public name, and
    numpy then imports testing and f2py: about 0.055 s of every command that imports
    scipy (docs/loading.md). Each becomes a stdlib LazyLoader module that runs in full on its
    first attribute access; modules already imported are left as they are.
    """
    import importlib.util

    import numpy as np

    for name in UNUSED_NUMPY:
        if name in sys.modules:
            continue
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        # as an import would: else numpy's __getattr__ runs `import numpy.ma as ma` for ever
        setattr(np, name.rpartition(".")[2], module)


def main() -> None:
    """The command line as a function: runs ``sys.argv`` and raises SystemExit like any click app."""
    small_pages()
    keep_freed_memory()
    app(prog_name="texprep")


def entry() -> None:
    """The ``texprep`` process: ``main``, then a quick exit (``quick_exit``); numpy's unused
    modules deferred first, which only a process of our own should do to its module table."""
    defer_unused_numpy()
    try:
        main()
    except SystemExit as exc:
        quick_exit(exc.code)
    quick_exit(0)


def quick_exit(code: object) -> None:
    """Exit with ``code`` without tearing the interpreter's objects down one by one.

    With numpy and scipy loaded that teardown takes 0.07-0.10 s (more on a loaded machine) and
    frees nothing the kernel would not. atexit handlers (weakref finalizers, multiprocessing's
    joins, logging) still run and the streams are flushed; with another thread alive, or a
    stream that cannot flush, this is a normal exit (docs/loading.md).
    """
    import atexit
    import os
    import threading

    if code is None:
        code = 0
    if not isinstance(code, int) or threading.active_count() > 1:
        raise SystemExit(code)
    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # e.g. a closed pipe: let Python report it as it does
        raise SystemExit(code) from None
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()

__all__ = ["app", "defer_unused_numpy", "entry", "keep_freed_memory", "main", "quick_exit", "small_pages"]
