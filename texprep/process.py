"""The ``texprep`` process's first code: what numpy reads as it loads, signals, temp files, then
the command line.

Nothing here imports numpy (nor does ``import texprep``), so the settings below are in place
before numpy and scipy load their OpenBLAS. SIGTERM is handled as ^C (exit 130), and every
temporary file of the process lives in one folder marked with its pid (docs/batch.md).
"""

from __future__ import annotations

import os

# what OpenBLAS reads for its thread count, in its order; a user's setting of any one wins
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def one_blas_thread() -> None:
    """OpenBLAS on one thread for this process and its children, unless the user chose.

    texprep's work has no big matrix products; OpenBLAS's pool only spins: at load and after
    each call its threads busy-wait on the other core (docs/performance.md, "Loading").
    """
    if not any(v in os.environ for v in BLAS_THREAD_VARS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


PROC_PREFIX = "texprep-proc-"  # + pid: one folder per texprep process, holding all its temp files
LOCK = ".lock"  # flocked by the process while it lives: a folder nobody locks is stale


def sweep_stale(root: str, prefix: str = PROC_PREFIX) -> list[str]:
    """Remove the temp folders of texprep processes that are gone (killed: SIGKILL, OOM, power).

    A folder is ours only if it has ``prefix`` (a process's, or texprep.isolate's children's)
    and our lock file; it is stale when no process holds the lock (which also holds across PID
    namespaces sharing one /tmp). Returns the removed.
    """
    import fcntl
    import shutil

    removed = []
    try:
        names = [n for n in os.listdir(root) if n.startswith(prefix)]
    except OSError:
        return removed
    for name in names:
        folder = os.path.join(root, name)
        try:
            fd = os.open(os.path.join(folder, LOCK), os.O_RDWR | os.O_NOFOLLOW)
        except OSError:
            continue  # being set up, or not a folder of ours
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            continue  # held: its process is alive
        finally:
            os.close(fd)
        shutil.rmtree(folder, ignore_errors=True)
        removed.append(folder)
    return removed


def private_tempdir() -> str | None:
    """Put this process's temporary files (and its children's) in a folder of its own.

    ``texprep-proc-<pid>-XXXX`` in the system temp folder, flocked while we live, removed at
    exit; what a killed run left is swept by the next run's start. None if it cannot be made.
    """
    import atexit
    import fcntl
    import shutil
    import tempfile

    root = tempfile.gettempdir()
    sweep_stale(root)
    try:
        tmp = tempfile.mkdtemp(prefix=f"{PROC_PREFIX}{os.getpid()}-", dir=root)
        fd = os.open(os.path.join(tmp, LOCK), os.O_CREAT | os.O_RDWR, 0o600)  # not inherited
        fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError:
        return None  # a read-only or full /tmp: commands that need temp files say so themselves
    tempfile.tempdir = tmp
    os.environ["TMPDIR"] = tmp  # pool workers and other children put theirs inside too

    def remove() -> None:
        shutil.rmtree(tmp, ignore_errors=True)
        os.close(fd)

    atexit.register(remove)
    return tmp


def terminate_as_interrupt() -> None:
    """SIGTERM (and SIGHUP) end a command as ^C does: cleanup runs, the exit code is 130."""
    import signal

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")

    for sig in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) is signal.SIG_DFL:  # never override a caller's own handler
            signal.signal(sig, interrupt)


def entry() -> None:
    """The console script ``texprep`` and ``python -m texprep``."""
    one_blas_thread()
    if os.name == "posix":
        terminate_as_interrupt()
        private_tempdir()
    from texprep.cli import entry as run

    run()
