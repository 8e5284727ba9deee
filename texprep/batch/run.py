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
    previous_run,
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


def _inputs_of(plan: RecipePlan) -> list[Path]:
    from texprep.registry import stage_inputs

    found = [Path(p) for c in plan.cells for p in (*c.inputs.values(), *stage_inputs(c.stages)) if p is not None]
    return [Path(os.path.realpath(p)) for p in dict.fromkeys(found)]


def _over_input(path: Path, inputs: list[Path]) -> Path | None:
    real = Path(os.path.realpath(path))
    return next((src for src in inputs if real == src or src in real.parents), None)


def check_plan(plan: RecipePlan) -> None:
    """Ids unique and filesystem-safe, no two cells writing one file, nothing over run.json,
    no output (nor the output folder) equal to or inside an input."""
    inputs = _inputs_of(plan)
    for what in (plan.out_dir, *(p for c in plan.cells for p in c.outputs)):
        src = _over_input(Path(what), inputs)
        if src is not None:
            where = "is" if Path(os.path.realpath(what)) == src else f"lies inside {src}, which is"
            raise InputError(f"this output {where} an input of the run; texprep never writes over its inputs", what)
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
    previous, owned = previous_run(store.path, overwrite=ctx.overwrite)  # refuses a file not ours
    steps = _check_batch_steps(plan, ctx)  # batch-level outputs (sheets/, report/): before any cell
    cache = _cache_root(ctx, out_dir)
    from texprep.ownership import check_cache_dir

    default_cache = os.path.abspath(cache) == os.path.abspath(out_dir / ".texprep-cache")
    check_cache_dir(cache, default=default_cache, mark=False)  # marked once the run holds its folder
    hash_cache = cache / HASHES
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
            mine = {k: owned[k] for k in map(os.path.abspath, cell.outputs) if k in owned}
            todo.append((index, replace(cell, owned=mine) if mine else cell))
    session = None
    if executor == "dask" and todo:  # connect first: a scheduler that does not answer writes nothing
        from texprep.batch.dask_executor import DaskSession

        session = DaskSession(scheduler, workers)
    lock = None
    try:
        lock = _lock(out_dir)
        check_cache_dir(cache, default=default_cache)
        store.write(doc(), force=True)  # skips recorded before any work; fails early if unwritable
        if session is not None:
            session.run(todo, ctx, finish)
        elif todo:
            from texprep.batch.executor import run_local

            run_local(todo, ctx, workers, finish)
        run_info["state"] = "finished"
        final = doc()
        for step in steps:  # each made from every cell's record (contact sheets, the report)
            final.setdefault("batch", {})[step.name] = dict(step(plan, final["cells"], ctx))
        final["exit_code"] = EXIT_CELLS_FAILED if final["summary"]["failed"] else 0
        store.write(final, force=True)
    except KeyboardInterrupt:
        run_info["state"] = "interrupted"
        _last_word(store, doc)
        save_cache(hash_cache)
        tally = counts(records, total)
        raise BatchInterrupted(
            f"interrupted: workers stopped; {total - tally['pending']} of {total} cells finished "
            f"and are recorded in {store.path}; run again to resume"
        ) from None
    except BaseException as exc:  # never leave run.json "running" after an exit
        run_info["state"] = "failed"
        run_info["error"] = str(exc) if isinstance(exc, TexprepError) else f"internal: {type(exc).__name__}"
        if lock is not None:
            _last_word(store, doc)
        raise
    finally:
        if session is not None:
            session.close()
        if lock is not None:
            os.close(lock)
    save_cache(hash_cache)
    return final


def _last_word(store: RunJson, doc: Callable[[], dict[str, Any]]) -> None:
    """Write run.json's final state; a record that cannot be written is not a second error."""
    try:
        store.write(doc(), force=True)
    except (TexprepError, OSError):
        pass


def _check_batch_steps(plan: RecipePlan, ctx: RunContext) -> tuple[Any, ...]:
    """The plan's batch-level steps, every folder they replace checked now (before any cell)."""
    from texprep.ownership import check_output_dir
    from texprep.registry import batch_steps, get_batch

    steps = batch_steps(plan)
    inputs = _inputs_of(plan)
    for step in steps:
        for target in step.outputs(plan):
            if _over_input(Path(target), inputs) is not None:
                raise InputError("this batch output lies inside an input of the run; texprep never writes over its inputs", target)
            check_output_dir(target, get_batch(step.name).command, overwrite=ctx.overwrite, inputs=inputs)
    return steps
