"""Helpers for the batch tests: a model x method x pack grid of real stages, and test-only stages.

Worker processes (pool, Dask) import this module when they unpickle a test stage's options,
which registers the test stages there too; tests/ is on their sys.path because it is on ours.
"""

from __future__ import annotations

import ctypes
import os
import time
from dataclasses import dataclass
from pathlib import Path

from texprep import registry
from texprep.batch import Cell, RecipePlan
from texprep.context import RunContext
from texprep.errors import InputError
from texprep.types import Asset


def _explode():
    raise RuntimeError("cannot unpickle this here")


class Poison:
    """Pickles fine, but unpickling it raises: a pool worker that gets it dies before the cell."""

    def __reduce__(self):
        return (_explode, ())


@dataclass(frozen=True)
class FailOptions:
    kind: str = "value"  # value | input | segfault
    payload: object = None  # e.g. a Poison


@registry.register("test.fail", FailOptions)
def fail(asset: Asset | None, options: FailOptions, ctx: RunContext) -> Asset:
    """Fail the way ``kind`` says: a bug, bad input, or a native crash that kills the process."""
    if options.kind == "segfault":
        ctypes.string_at(0)  # a real SIGSEGV in native code, outside texprep.isolate
    if options.kind == "input":
        raise InputError("this test input is bad", ctx.values.get("model"))
    raise ValueError(f"boom in {ctx.values.get('model')}\nsecond line")


@dataclass(frozen=True)
class SleepOptions:
    seconds: float = 0.1


@registry.register("test.sleep", SleepOptions)
def sleep(asset: Asset | None, options: SleepOptions, ctx: RunContext) -> Asset:
    """Wait, so a test can catch a batch halfway."""
    time.sleep(options.seconds)
    return asset


@dataclass(frozen=True)
class GateOptions:
    folder: str = ""
    seconds: float = 120.0  # bounded: a gated cell goes on by itself if no test ever opens the gate


@registry.register("test.gate", GateOptions)
def gate(asset: Asset | None, options: GateOptions, ctx: RunContext) -> Asset:
    """The first cell to get here passes; the others wait for ``folder/open`` (a batch caught halfway)."""
    folder = Path(options.folder)
    try:
        os.close(os.open(folder / "first", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return asset
    except FileExistsError:
        pass
    deadline = time.monotonic() + options.seconds
    while not (folder / "open").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return asset


def stages_for(model: Path, method: str, pack: Path | None, extra: tuple = ()) -> tuple:
    stages = [registry.make("load", path=model)]
    if pack is not None:
        stages.append(registry.make("material.ingest", pack=pack))
    stages += [registry.make(f"uv.{method}"), registry.make("tangents"), *extra, registry.make("export.glb")]
    return tuple(stages)


def make_cell(ctx: RunContext, model: Path, method: str, pack: Path | None, extra: tuple = ()) -> Cell:
    values = {"model": model.stem, "method": method, "pack": pack.name if pack else "none"}
    stages = stages_for(model, method, pack, extra)
    cctx = ctx.with_values(**values)
    outputs = tuple(out for s in stages for out in s.outputs(cctx))
    inputs = {"model": model, **({"pack": pack} if pack else {})}
    return Cell(id="__".join(values.values()), values=values, inputs=inputs, stages=stages, outputs=outputs)


def grid_plan(out: Path, models, methods, packs=(None,), extra: tuple = (), name: str = "grid") -> RecipePlan:
    """Every model x method x pack, each cell load -> [ingest] -> uv -> tangents -> export.glb."""
    ctx = RunContext(out_dir=out, name_template="{model}__{method}__{pack}.glb", cache_dir=out.parent / f".cache-{out.name}")
    cells = tuple(make_cell(ctx, Path(m), meth, p and Path(p), extra) for m in models for meth in methods for p in packs)
    return RecipePlan(name, None, out, cells, ctx)


def output_bytes(plan: RecipePlan) -> dict[str, bytes]:
    return {os.path.relpath(p, plan.out_dir): Path(p).read_bytes() for c in plan.cells for p in c.outputs}


def stable(doc: dict) -> dict:
    """run.json without what may differ between two runs of one plan (timings, the run key)."""
    cells = [{k: v for k, v in c.items() if k != "timings"} for c in doc["cells"]]
    return {**{k: v for k, v in doc.items() if k != "run"}, "cells": cells}


RESUME_MODELS = ("sphere.ply", "suzanne.obj", "gazebo.obj", "not_convex.obj")
RESUME_METHODS = ("box", "cylindrical", "spherical")


def resume_plan(out: Path, data: Path, pack: Path, pause: float, gate: str | None = None) -> RecipePlan:
    """12 real cells (4 small shared models x 3 projections, one pack), each paused ``pause`` s.

    ``gate``: a folder; only the first cell to start finishes, the others wait for ``gate/open``.
    """
    models = [data / "models" / m for m in RESUME_MODELS]
    extra = (registry.make("test.sleep", seconds=pause),)
    if gate is not None:
        extra += (registry.make("test.gate", folder=gate),)
    return grid_plan(out, models, RESUME_METHODS, (pack,), extra=extra)


def drive(out: str, data: str, pack: str, pause: float, workers: int, gate: str | None = None) -> None:
    """A batch in a child process, its errors shown as the CLI shows them (for kill tests).

    Each finished cell prints ``<status> <id>`` on stdout once the runner holds its record.
    """
    import sys

    from texprep.batch import run_batch
    from texprep.errors import TexprepError

    def said(done: int, total: int, record: dict) -> None:
        print(record["status"], record["id"], flush=True)

    try:
        run_batch(resume_plan(Path(out), Path(data), Path(pack), pause, gate), workers=workers, progress=said)
    except TexprepError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(exc.exit_code)
