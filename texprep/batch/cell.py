"""The batch contract: a Cell is one point of a recipe's matrix, a RecipePlan is all of them.

The recipe loader (texprep.recipe) produces these; the executors in texprep.batch run them.
Everything a Cell holds pickles (stages travel by name), so any executor can ship it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from texprep.context import RunContext
from texprep.registry import BatchStep, Stage


@dataclass(frozen=True)
class Cell:
    id: str                          # unique, stable, filesystem-safe, e.g. "bust__cylindrical__wood"
    values: Mapping[str, str]        # matrix values of this cell (model, pack, method, ...)
    inputs: Mapping[str, Path]       # files/folders whose CONTENT keys resume (model file, pack folder/zip)
    stages: tuple[Stage, ...]        # texprep.registry.Stage values, picklable
    outputs: tuple[Path, ...]        # every file the cell will write, known before it runs
    # outputs an earlier run record proves texprep wrote (absolute path -> sha256): replaceable
    owned: Mapping[str, str] = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class RecipePlan:
    name: str
    source: Path | None              # the recipe file
    out_dir: Path
    cells: tuple[Cell, ...]
    ctx: RunContext                  # shared settings; each cell runs with ctx.with_values(**cell.values)
    after: tuple[BatchStep, ...] = ()  # batch-level steps the recipe declares ([[batch]] tables)
