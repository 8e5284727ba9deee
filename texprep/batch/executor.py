"""The local executors: a plain loop in this process, or a process pool of spawned workers.

Both call ``on_done(index, record)`` in this process as each cell finishes. A pool worker that
dies (a native crash outside texprep.isolate, the OOM killer) breaks the whole pool; the cells
it had started are then rerun one each in an isolated child, which names the signal for the
culprit, and the cells it had not started go to a fresh pool.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import sys
import types
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
    wait,
)
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from texprep.batch.cell import Cell
from texprep.batch.worker import (
    base_record,
    init_pool_worker,
    pool_task,
    run_cell,
    shippable,
)
from texprep.context import RunContext
from texprep.errors import TexprepError, one_line

OnDone = Callable[[int, dict[str, Any]], None]
# what a forkserver imports once, so each worker forked from it starts warm
PRELOAD = [
    "texprep.batch.worker", "texprep.stages", "texprep.geometry.io", "texprep.geometry.tangents",
    "texprep.gltf", "texprep.ingest", "trimesh", "PIL.Image",
]


def mp_context() -> Any:
    """'forkserver' where there is one, else 'spawn'; never 'fork' (the parent may run threads)."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)  # takes effect when this process first starts one
        return ctx
    return multiprocessing.get_context("spawn")


@contextlib.contextmanager
def main_hidden() -> Iterator[None]:
    """Start workers without re-running the caller's script (as texprep.isolate does).

    multiprocessing re-imports ``__main__`` in each new worker, which runs a script without an
    ``if __name__ == "__main__"`` guard again; while workers start, a bare module stands in.
    """
    main = sys.modules.get("__main__")
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        yield
    finally:
        sys.modules["__main__"] = main


# one worker per core: BLAS/OpenMP threads inside each worker only spin against the others
SINGLE_THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_workers() -> Iterator[None]:
    """Workers (and a forkserver) started inside inherit one BLAS thread, unless the user set one."""
    added = [k for k in SINGLE_THREAD_ENV if k not in os.environ]
    for key in added:
        os.environ[key] = "1"
    try:
        yield
    finally:
        for key in added:
            os.environ.pop(key, None)


def default_workers() -> int:
    return os.cpu_count() or 1


def run_loop(cells: Sequence[tuple[int, Cell]], ctx: RunContext, on_done: OnDone) -> None:
    """One worker: every cell in this process, in order."""
    for index, cell in cells:
        on_done(index, run_cell(cell, ctx))


def failed_record(cell: Cell, ctx: RunContext, error: str) -> dict[str, Any]:
    from texprep import __version__

    record = base_record(cell, ctx.out_dir)
    record.update(status="failed", error=error, texprep_version=__version__)
    record["timings"] = {"total_s": 0.0, "hash_s": 0.0, "stages": []}
    return record


def _kill(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: kill its workers (there is no public call for this before 3.14)."""
    for proc in list(getattr(pool, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.kill()
    pool.shutdown(wait=True, cancel_futures=True)


def _isolated(cell: Cell, ctx: RunContext) -> dict[str, Any]:
    """A suspect cell alone in a child process, so its crash is its own (and named)."""
    from texprep.isolate import run_isolated

    try:
        return run_isolated(run_cell, cell, ctx, label=f"cell {cell.id}", timeout=None)
    except TexprepError as exc:
        return failed_record(cell, ctx, f"{one_line(exc)} (the worker process died running this cell)")


def _pool_round(
    cells: Sequence[tuple[int, Cell]], ctx: RunContext, workers: int, on_done: OnDone
) -> tuple[list[tuple[int, Cell]], list[tuple[int, Cell]]]:
    """Run ``cells`` in one pool; return (started but lost, never started) if the pool broke."""
    mp = mp_context()
    started = mp.SimpleQueue()
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(cells)), mp_context=mp,
        initializer=init_pool_worker, initargs=(started, os.getpid()),
    )
    lost: set[int] = set()
    began: set[int] = set()
    by_index = dict(cells)
    try:
        futures: dict[Future, int] = {}
        with main_hidden(), single_threaded_workers():  # workers start inside submit()
            for index, cell in cells:
                try:
                    futures[pool.submit(pool_task, index, shippable(cell), ctx)] = index
                except BrokenProcessPool:  # a worker died while we were still submitting
                    lost.add(index)
        todo = set(futures)
        while todo:
            done, todo = wait(todo, return_when=FIRST_COMPLETED)
            while not started.empty():  # drained as cells finish, so the pipe never fills
                began.add(started.get())
            for fut in sorted(done, key=futures.__getitem__):
                index = futures[fut]
                try:
                    record = fut.result()
                except BrokenProcessPool:
                    lost.add(index)
                    continue
                except Exception as exc:  # the call or its result did not pickle, and so on
                    record = failed_record(by_index[index], ctx, one_line(exc))
                on_done(index, record)
        pool.shutdown(wait=True)
        while not started.empty():
            began.add(started.get())
    except BaseException:
        _kill(pool)
        raise
    finally:
        started.close()
    suspects = [(i, c) for i, c in cells if i in lost and i in began]
    untouched = [(i, c) for i, c in cells if i in lost and i not in began]  # keeps the order
    if not suspects and len(untouched) == len(cells):  # no worker got to a cell: try one alone
        suspects, untouched = untouched[:1], untouched[1:]
    return suspects, untouched


def input_bytes(cell: Cell) -> int:
    """The size of a cell's input files (folders count 0): a cheap guess at its work."""
    total = 0
    for path in cell.inputs.values():
        with contextlib.suppress(OSError):
            if os.path.isfile(path):
                total += os.path.getsize(path)
    return total


def biggest_first(cells: Sequence[tuple[int, Cell]]) -> list[tuple[int, Cell]]:
    """Start the heaviest cells first, so no big one is left running alone at the end."""
    return sorted(cells, key=lambda ic: -input_bytes(ic[1]))


def run_pool(cells: Sequence[tuple[int, Cell]], ctx: RunContext, workers: int, on_done: OnDone) -> None:
    """``workers`` worker processes share the cells; a broken pool is replaced until all ran."""
    ctx = ctx.shippable()
    todo = [(i, shippable(c)) for i, c in biggest_first(cells)]
    while todo:
        suspects, todo = _pool_round(todo, ctx, workers, on_done)
        if suspects:
            with ThreadPoolExecutor(max_workers=workers) as threads:  # each one is its own child
                futures = {threads.submit(_isolated, cell, ctx): i for i, cell in suspects}
                for fut, index in sorted(futures.items(), key=lambda kv: kv[1]):
                    on_done(index, fut.result())


def run_local(
    cells: Sequence[tuple[int, Cell]], ctx: RunContext, workers: int | None, on_done: OnDone
) -> None:
    workers = default_workers() if workers is None else workers
    if workers <= 1 or len(cells) <= 1:
        run_loop(cells, ctx, on_done)
    else:
        run_pool(cells, ctx, workers, on_done)
