"""The Dask executor: each cell is one task on a dask.distributed cluster.

``scheduler`` is an address (``tcp://host:8786``), a ``distributed.Client`` or a cluster object
(``LocalCluster``, dask-jobqueue, dask-kubernetes: anything with ``scheduler_address``); None
starts a LocalCluster of worker processes here for the run. The workers must see the inputs
and the output folder at the same paths and run the same texprep version (docs/batch.md).
"""

from __future__ import annotations

import contextlib
import os
import time
import uuid
from collections.abc import Sequence
from dataclasses import fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from texprep import __version__
from texprep.batch.cell import Cell
from texprep.batch.dask_handshake import CONNECT_TIMEOUT_S, bounded, check_address, probe
from texprep.batch.executor import OnDone, default_workers, failed_record, input_bytes
from texprep.batch.worker import run_cell_checked, shippable
from texprep.context import RunContext
from texprep.errors import InputError, one_line, require
from texprep.registry import Stage


class DaskSession:
    """A connected Client (made before anything is written) and what to close after the run."""

    def __init__(self, scheduler: Any, workers: int | None) -> None:
        self.distributed = require("distributed", "dask")
        self.client, self._owned = _connect(self.distributed, scheduler, workers)

    def close(self) -> None:
        for thing in self._owned:  # ours only, never the caller's Client or cluster
            with contextlib.suppress(Exception):
                thing.close()

    def run(self, cells: Sequence[tuple[int, Cell]], ctx: RunContext, on_done: OnDone) -> None:
        """Submit every cell (pure=False, keyed by cell id); hand each record over as it lands."""
        client, distributed = self.client, self.distributed
        ctx = absolute_ctx(ctx.shippable())  # a worker's working folder is not ours
        cells = [(index, absolute_cell(cell)) for index, cell in cells]
        run_id = uuid.uuid4().hex[:8]  # keys stay unique when one scheduler serves many runs
        futures: dict[Any, tuple[int, Cell]] = {}
        try:
            for index, cell in cells:
                fut = client.submit(
                    run_cell_checked, shippable(cell), ctx, __version__,
                    key=f"texprep-cell-{cell.id}-{run_id}", pure=False,
                    priority=input_bytes(cell),  # the heaviest cells start first
                )
                futures[fut] = (index, cell)
            for fut in distributed.as_completed(list(futures)):
                index, cell = futures[fut]
                try:
                    record = fut.result()
                except Exception as exc:  # KilledWorker (it died, also on retries), a lost connection
                    record = failed_record(cell, ctx, f"dask: {one_line(exc)}")
                record = outputs_seen(record, cell, ctx)
                on_done(index, record)
                fut.release()
        except BaseException:
            with contextlib.suppress(Exception):
                client.cancel(list(futures), force=True)
            raise


def _absolute(path: Any) -> Any:
    return Path(os.path.abspath(path)) if isinstance(path, Path) else path


def absolute_ctx(ctx: RunContext) -> RunContext:
    """``ctx`` with its output and cache folders absolute (as this process sees them)."""
    return replace(ctx, out_dir=_absolute(ctx.out_dir), cache_dir=_absolute(ctx.cache_dir))


def absolute_cell(cell: Cell) -> Cell:
    """``cell`` with absolute inputs, outputs and path options, so every worker writes where we look."""
    stages = []
    for stage in cell.stages:
        opts = stage.options
        if is_dataclass(opts):
            changed = {f.name: _absolute(getattr(opts, f.name)) for f in fields(opts)
                       if isinstance(getattr(opts, f.name), Path) and not getattr(opts, f.name).is_absolute()}
            opts = replace(opts, **changed) if changed else opts
        stages.append(Stage(stage.name, opts))
    return replace(
        shippable(cell), inputs={k: _absolute(Path(v)) for k, v in cell.inputs.items()},
        outputs=tuple(_absolute(Path(p)) for p in cell.outputs), stages=tuple(stages),
    )


def outputs_seen(record: dict[str, Any], cell: Cell, ctx: RunContext) -> dict[str, Any]:
    """An ok record whose outputs are not here, at the size the worker wrote, becomes a failure.

    A worker on another machine may not share the output folder: its "ok" must not be trusted.
    """
    if record.get("status") != "ok":
        return record
    for item in record.get("outputs", []):
        path = Path(item["path"])
        path = path if path.is_absolute() else Path(ctx.out_dir or ".") / path
        try:
            seen = path.stat().st_size == item["bytes"]
        except OSError:
            seen = False
        if not seen:
            return failed_record(cell, ctx, f"{path}: the worker wrote this output but it is not here "
                                            "(the workers must see the output folder at the same path)")
    return record


def _connect(distributed: Any, scheduler: Any, workers: int | None) -> tuple[Any, list[Any]]:
    if isinstance(scheduler, distributed.Client):
        return scheduler, []
    if scheduler is None:
        cluster = distributed.LocalCluster(
            n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
            dashboard_address=None,
        )
        client = distributed.Client(cluster)
        return client, [client, cluster]
    deadline = time.monotonic() + CONNECT_TIMEOUT_S
    address = getattr(scheduler, "scheduler_address", scheduler)
    if not isinstance(address, str):
        raise InputError(f"scheduler must be an address such as tcp://host:8786, a Client or a cluster, got {scheduler!r}")
    target = scheduler  # a cluster object goes to distributed as it is
    if isinstance(scheduler, str):
        address = target = check_address(scheduler)
        probe(address, deadline)  # a silent or foreign server fails here, before distributed reads it

    def make() -> Any:
        return distributed.Client(target, timeout=max(deadline - time.monotonic(), 0.1))

    client = bounded(make, deadline, address)
    return client, [client]
