"""The Dask executor: each cell is one task on a dask.distributed cluster.

``scheduler`` is an address (``tcp://host:8786``), a ``distributed.Client`` or a cluster object
(``LocalCluster``, dask-jobqueue, dask-kubernetes: anything with ``scheduler_address``); None
starts a LocalCluster of worker processes here for the run. The workers must see the inputs
and the output folder at the same paths and run the same texprep version (docs/batch.md).
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Sequence
from typing import Any

from texprep import __version__
from texprep.batch.cell import Cell
from texprep.batch.executor import OnDone, default_workers, failed_record, input_bytes
from texprep.batch.worker import one_line, run_cell_checked, shippable
from texprep.context import RunContext
from texprep.errors import InputError, require

CONNECT_TIMEOUT_S = 5.0  # a scheduler that does not answer fails in this long, not a hang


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
        ctx = ctx.shippable()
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
                on_done(index, record)
                fut.release()
        except BaseException:
            with contextlib.suppress(Exception):
                client.cancel(list(futures), force=True)
            raise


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
    address = getattr(scheduler, "scheduler_address", scheduler)
    try:
        client = distributed.Client(address, timeout=CONNECT_TIMEOUT_S)
    except ValueError as exc:  # e.g. an unknown scheme
        raise InputError(f"{address!r} is not a Dask scheduler address: {' '.join(str(exc).split())}") from None
    except (OSError, TimeoutError):
        raise InputError(f"the Dask scheduler {address} did not answer within {CONNECT_TIMEOUT_S:g} s") from None
    return client, [client]
