"""The ``texprep`` process's first code: what numpy reads as it loads, then the command line.

Nothing here imports numpy (nor does ``import texprep``), so the settings below are in place
before numpy and scipy load their OpenBLAS.
"""

from __future__ import annotations

import os

# what OpenBLAS reads for its thread count, in its order; a user's setting of any one wins
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def one_blas_thread() -> None:
    """OpenBLAS on one thread for this process and its children, unless the user chose.

    texprep's work has no big matrix products; OpenBLAS's pool only spins: at load and after
    each call its threads busy-wait on the other core. On 2 cores that was 0.4 s of CPU in the
    bake and in the 1.1M unwrap, beside the work (docs/loading.md).
    """
    if not any(v in os.environ for v in BLAS_THREAD_VARS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def entry() -> None:
    """The console script ``texprep`` and ``python -m texprep``."""
    one_blas_thread()
    from texprep.cli import entry as run

    run()
