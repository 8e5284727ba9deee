"""Batch runs of a recipe's cells: local process pool or Dask, run.json, resume (docs/batch.md)."""

from texprep.batch.cell import Cell, RecipePlan
from texprep.batch.run import EXECUTORS, EXIT_CELLS_FAILED, BatchInterrupted, check_plan, run_batch
from texprep.batch.worker import run_cell

__all__ = [
    "EXECUTORS", "EXIT_CELLS_FAILED", "BatchInterrupted", "Cell", "RecipePlan",
    "check_plan", "run_batch", "run_cell",
]
