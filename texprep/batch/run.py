"""run_batch: check a plan, skip the cells a previous run finished, run the rest, keep run.json.

run.json is rewritten (temp file + rename) as cells finish, so a run killed at any moment
leaves a consistent record of every cell that finished; the next run skips those (resume).
"""

from __future__ import annotations

import datetime as dt
import os
import re
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from texprep.atomic import os_error
from texprep.batch.cell import Cell, RecipePlan
from texprep.batch.hashing import input_hashes, load_cache, remember, save_cache
from texprep.batch.records import (
    RUN_JSON,
    RunJson,
    counts,
    document,
    outputs_intact,
    read_previous,
    rel_path,
    resume_key,
)
from texprep.batch.worker import base_record
from texprep.context import RunContext
from texprep.errors import InputError, TexprepError

EXECUTORS = ("local", "dask")
HASHES = "hashes.json"  # file hashes by (path, size, mtime_ns), kept in the cache folder
EXIT_CELLS_FAILED = 4  # the run finished but some cells failed (see docs/batch.md)
SAFE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._=+-]*")
Progress = Callable[[int, int, dict[str, Any]], None]  # (cells done, cells in all, record)


class BatchInterrupted(TexprepError):
    """^C stopped the run: workers are stopped and run.json records every finished cell."""

    exit_code = 130


def check_plan(plan: RecipePlan) -> None:
    """Ids unique and filesystem-safe, no two cells writing one file, nothing over run.json."""
    seen: dict[str, str] = {}
    owner: dict[str, str] = {os.path.abspath(plan.out_dir / RUN_JSON): "the run record"}
    for cell in plan.cells:
        if not SAFE_ID.fullmatch(cell.id):
            raise InputError(f"cell id {cell.id!r} is not filesystem-safe (letters, digits, . _ = + -)")
        if cell.id in seen:
            raise InputError(f"two cells have the id {cell.id!r}")
        seen[cell.id] = cell.id
        for out in cell.outputs:
            key = os.path.abspath(out)
            if key in owner:
                raise InputError(f"cells {owner[key]} and {cell.id} would both write this file", out)
            owner[key] = cell.id


def _finished_before(cell: Cell, previous: dict[str, Any] | None, out_dir: Path) -> dict[str, Any] | None:
    """The previous record as a 'skipped' one if it still holds for ``cell``, else None."""
    if previous is None:
        return None
    t0 = time.perf_counter()
    try:
        inputs = input_hashes(cell.inputs)
    except InputError:
        return None  # run_cell will record the one-line reason
    declared = [rel_path(p, out_dir) for p in cell.outputs]
    if (
        previous.get("key") != resume_key(cell, inputs, out_dir)
        or [o.get("path") for o in previous.get("outputs", [])] != declared
        or not outputs_intact(previous, out_dir)
    ):
        return None
    record = dict(previous, status="skipped", inputs=inputs)
    earlier = previous.get("timings") or {}
    if previous.get("status") == "skipped":  # keep the timings of the run that did the work
        earlier = earlier.get("previous")
    record["timings"] = {"check_s": round(time.perf_counter() - t0, 6), "previous": earlier}
    return record


def _pending(cell: Cell, out_dir: Path) -> dict[str, Any]:
    return {**base_record(cell, out_dir), "status": "pending"}


def _lock(out_dir: Path) -> int | None:
    """Hold an flock on the output folder itself: two runs must not share one run.json."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on Windows
        return None
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(out_dir, os.O_RDONLY)
    except OSError as exc:
        raise os_error(exc, out_dir, "cannot use the output folder") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise InputError("another texprep run is writing to this output folder; wait for it or pick another", out_dir) from None
    return fd


def _cache_root(ctx: RunContext, out_dir: Path) -> Path:
    root = getattr(ctx, "cache_root", None)
    return root() if callable(root) else (ctx.cache_dir or out_dir / ".texprep-cache")


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def run_batch(
    plan: RecipePlan,
    *,
    executor: str = "local",
    workers: int | None = None,
    scheduler: Any = None,
    resume: bool = True,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run every cell of ``plan``; return the run summary, also written as ``out_dir/run.json``.

    ``executor``: "local" (a process pool of ``workers``, default os.cpu_count(); 1 is a plain
    loop here) or "dask" (``scheduler``: an address, Client or cluster; None starts a
    LocalCluster). ``resume``: skip cells a previous run.json recorded as finished whose inputs,
    stages and outputs are unchanged. ``progress(done, total, record)`` is called in this
    process as each cell finishes or is skipped. ^C raises BatchInterrupted (exit 130).
    """
    if executor not in EXECUTORS:
        raise InputError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise InputError(f"workers must be a whole number of at least 1, got {workers!r}")
    check_plan(plan)
    if executor == "local" and workers is None:
        from texprep.batch.executor import default_workers

        workers = default_workers()
    out_dir = Path(plan.out_dir)
    ctx: RunContext = plan.ctx if plan.ctx.out_dir is not None else replace(plan.ctx, out_dir=out_dir)
    started, t0 = _now(), time.perf_counter()
    run_info: dict[str, Any] = {
        "state": "running", "executor": executor, "workers": workers,
        "scheduler": None if scheduler is None else str(getattr(scheduler, "scheduler_address", scheduler)),
        "out_dir": str(out_dir), "started": started,
    }
    plan_info = {"name": plan.name, "source": None if plan.source is None else str(plan.source)}
    total = len(plan.cells)
    records: list[dict[str, Any] | None] = [None] * total
    store = RunJson(out_dir / RUN_JSON)
    previous = read_previous(store.path, overwrite=ctx.overwrite)  # refuses a file not ours
    hash_cache = _cache_root(ctx, out_dir) / HASHES
    load_cache(hash_cache)
    if not resume:
        previous = {}

    def doc() -> dict[str, Any]:
        cells = [r if r is not None else _pending(c, out_dir) for r, c in zip(records, plan.cells, strict=True)]
        run_info["wall_s"] = round(time.perf_counter() - t0, 6)
        return document(plan_info, cells, run_info)

    def finish(index: int, record: dict[str, Any], *, write: bool = True) -> None:
        records[index] = record
        if write and record["status"] == "ok":  # the worker hashed them: no need to again
            for out in record["outputs"]:
                remember(out_dir / out["path"], out["sha256"])
            for info in record["inputs"].values():
                if info.get("kind") == "file":
                    remember(info["path"], info["sha256"])
        if write:
            store.write(doc())
        if progress is not None:
            progress(sum(r is not None for r in records), total, record)

    todo = []
    for index, cell in enumerate(plan.cells):
        skipped = _finished_before(cell, previous.get(cell.id), out_dir) if resume else None
        if skipped is not None:
            finish(index, skipped, write=False)
        else:
            todo.append((index, cell))
    session = None
    if executor == "dask" and todo:  # connect first: a scheduler that does not answer writes nothing
        from texprep.batch.dask_executor import DaskSession

        session = DaskSession(scheduler, workers)
    lock = None
    try:
        lock = _lock(out_dir)
        store.write(doc(), force=True)  # skips recorded before any work; fails early if unwritable
        if session is not None:
            session.run(todo, ctx, finish)
        elif todo:
            from texprep.batch.executor import run_local

            run_local(todo, ctx, workers, finish)
    except KeyboardInterrupt:
        run_info["state"] = "interrupted"
        store.write(doc(), force=True)
        save_cache(hash_cache)
        tally = counts(records, total)
        raise BatchInterrupted(
            f"interrupted: workers stopped; {total - tally['pending']} of {total} cells finished "
            f"and are recorded in {store.path}; run again to resume"
        ) from None
    finally:
        if session is not None:
            session.close()
        if lock is not None:
            os.close(lock)
    run_info["state"] = "finished"
    final = doc()
    from texprep.render.sheet import batch_sheets, wants_sheets  # numpy only; no GL needed

    if wants_sheets(plan):  # a render stage's contact sheets are made from every cell's frames
        final["sheets"] = batch_sheets(plan, final["cells"], ctx, overwrite=ctx.overwrite)
    final["exit_code"] = EXIT_CELLS_FAILED if final["summary"]["failed"] else 0
    store.write(final, force=True)
    save_cache(hash_cache)
    return final
