"""What runs for one cell, wherever it runs: in this process, a pool worker or a Dask worker."""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import signal
import sys
import threading
import time
import traceback
from dataclasses import replace
from typing import Any

from texprep import __version__, registry
from texprep.batch.cell import Cell
from texprep.batch.hashing import input_hashes
from texprep.batch.records import describe_outputs, resume_key, stage_list
from texprep.context import RunContext
from texprep.errors import TexprepError, one_line

_PR_SET_PDEATHSIG = 1



def base_record(cell: Cell, out_dir: Any) -> dict[str, Any]:
    """The fields of a cell's record that the plan alone decides."""
    from texprep.batch.records import rel_path

    return {
        "id": cell.id,
        "values": dict(sorted(cell.values.items())),
        "inputs": {name: {"path": str(path)} for name, path in sorted(cell.inputs.items())},
        "stages": stage_list(cell),
        "outputs": [{"path": rel_path(p, out_dir)} for p in cell.outputs],
    }


def run_cell(cell: Cell, ctx: RunContext) -> dict[str, Any]:
    """Run one cell's stages with ``ctx.with_values(**cell.values)``; return its run.json record.

    Never raises for a failing cell (a TexprepError, any exception, a native crash that
    texprep.isolate turned into NativeCrash): the record says ``"status": "failed"`` and gives
    the one-line error. KeyboardInterrupt and SystemExit still propagate.
    """
    t0 = time.perf_counter()
    out_dir = ctx.out_dir
    record = base_record(cell, out_dir)
    record.update(status="failed", error=None, texprep_version=__version__)
    stage_times: list[dict[str, Any]] = []
    marks: list[float] = []
    t_work = None
    before = {str(p): _stat(p) for p in cell.outputs}

    def on_stage(stage: registry.Stage) -> None:
        marks.append(time.perf_counter())
        stage_times.append({"name": stage.name})

    try:
        inputs = input_hashes(cell.inputs)
        record["inputs"] = inputs
        record["key"] = resume_key(cell, inputs, out_dir)
        t_work = time.perf_counter()
        registry.run(cell.stages, None, ctx.with_values(**cell.values), on_stage=on_stage, owned=cell.owned)
        marks.append(time.perf_counter())
        record["outputs"] = describe_outputs(cell, out_dir)
        record["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - a failing cell is data; the batch goes on
        record["error"] = one_line(exc)
        record["error_type"] = type(exc).__name__  # e.g. NativeCrash: a report's cell says which
        if isinstance(exc, TexprepError) and exc.path:
            record["error_file"] = exc.path  # the file the line starts with (a report's row names it already)
        if not isinstance(exc, TexprepError):
            record["traceback"] = "".join(traceback.format_exception(exc))
        marks.append(time.perf_counter())
        if stage_times:  # the outputs were checked and some stages ran: what they wrote is ours
            record["written"] = _written(cell, before, out_dir)
    for i, item in enumerate(stage_times):
        item["s"] = round(marks[i + 1] - marks[i], 6)
    total = time.perf_counter() - t0
    record["timings"] = {
        "total_s": round(total, 6),
        "hash_s": round((t_work or time.perf_counter()) - t0, 6),
        "stages": stage_times,
    }
    return record


def _stat(path: Any) -> tuple[int, int, int] | None:
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns


def _written(cell: Cell, before: dict[str, Any], out_dir: Any) -> list[dict[str, Any]]:
    """The declared outputs a failed cell wrote before it failed (new or changed files): its own,
    so the next run may replace them (texprep.ownership.check_outputs)."""
    from texprep.batch.hashing import file_sha256
    from texprep.batch.records import rel_path

    out = []
    for path in cell.outputs:
        now = _stat(path)
        if now is None or now == before.get(str(path)) or os.path.islink(path):
            continue
        with contextlib.suppress(TexprepError):
            out.append({"path": rel_path(path, out_dir), "sha256": file_sha256(path), "bytes": now[1]})
    return out


def shippable(cell: Cell) -> Cell:
    """A copy of ``cell`` whose mappings are plain dicts (a mappingproxy does not pickle)."""
    return replace(cell, values=dict(cell.values), inputs=dict(cell.inputs), owned=dict(cell.owned))


def run_cell_checked(cell: Cell, ctx: RunContext, version: str) -> dict[str, Any]:
    """run_cell on a remote worker, refusing one whose texprep version differs from the caller's."""
    if version != __version__:
        record = base_record(cell, ctx.out_dir)
        record.update(
            status="failed",
            texprep_version=__version__,
            error=f"worker runs texprep {__version__}, this run needs {version}: install the same version on every worker",
            timings={"total_s": 0.0, "hash_s": 0.0, "stages": []},
        )
        return record
    return run_cell(cell, ctx)


_started: Any = None  # the pool's queue of "cell started" notes (set by the initializer)


def init_pool_worker(started: Any = None, parent: int | None = None) -> None:
    """Pool worker initializer: dies with the parent, deaf to ^C, notes the cells it starts."""
    global _started
    _started = started
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles ^C and stops the pool
    if sys.platform.startswith("linux"):  # dies with its own parent (the forkserver, or us)
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if parent is not None:
        threading.Thread(target=_exit_when_gone, args=(parent,), daemon=True).start()


def _exit_when_gone(pid: int) -> None:
    """Exit as soon as process ``pid`` ends (a forkserver outlives the run that started it)."""
    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError):
        fd = None
    if fd is not None:
        select.select([fd], [], [])  # readable once the process has exited
    else:
        while True:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            except PermissionError:
                pass
            time.sleep(0.5)
    os._exit(1)


def pool_task(index: int, cell: Cell, ctx: RunContext) -> dict[str, Any]:
    """run_cell in a pool worker, first telling the parent which cell this worker holds."""
    if _started is not None:
        _started.put(index)  # a SimpleQueue writes at once: the note survives a crash that follows
    return run_cell(cell, ctx)
