"""`texprep run`: load a recipe (pipelines/*.toml), show or run its cells with a progress bar."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, err_console, handle_errors

OVERWRITE = flags.overwrite(help="Replace files at the cells' output paths that texprep cannot prove it wrote "
                         "(never an input, never through a symlink; docs/safety.md).")

EXAMPLES = """
Examples:

  texprep run pipelines/demo.toml -o out/demo

  texprep run pipelines/models.toml --set 'inputs.model="scans/*.ply"' --set 'matrix.method=["box"]'

  texprep run pipelines/packs.toml --dry-run

  texprep run pipelines/demo.toml -o out/demo --overwrite

  texprep run pipelines/models.toml --executor dask --scheduler tcp://10.0.0.5:8786 --json

Exit codes: 0 every cell ok (or skipped: finished before), 4 some cells failed (run.json says
which and why), 2 bad input (recipe, inputs, output folder), 130 interrupted.
"""


@app.command(epilog=EXAMPLES)
@handle_errors
def run(
    recipe: Path = typer.Argument(..., help="Recipe file (TOML): inputs, matrix and [[stage]] list; see docs/recipes.md."),
    output: Path | None = flags.output(None, help="Output folder (overrides the recipe's output)."),
    overrides: list[str] = typer.Option(
        [], "--set", help="Override a recipe value: KEY=VALUE, dotted keys, TOML values (matrix.method=[\"box\"], stage.3.tile_size=0.5). Repeatable."
    ),
    dry_run: bool = typer.Option(False, "--dry-run", help="Print the plan (cells, their stages and outputs); run nothing."),
    as_json: bool = flags.as_json(help="Print the run summary (or, with --dry-run, the plan) as JSON."),
    executor: str = typer.Option("local", "--executor", help="local (a process pool) or dask (dask.distributed)."),
    workers: int | None = typer.Option(None, "--workers", help="Worker processes (default: the number of cores; 1 runs the cells in a plain loop)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Dask scheduler address, e.g. tcp://host:8786 (default: a local cluster)."),
    fresh: bool = typer.Option(False, "--no-resume", help="Run every cell again, even those a previous run finished."),
    overwrite: bool = OVERWRITE,
) -> None:
    """Run a recipe: every cell of its matrix (models x methods x packs ...) through its stage list."""
    from texprep.recipe import describe, load_recipe, plan_dict

    plan = load_recipe(recipe, overrides, out_dir=output)
    if overwrite:
        from dataclasses import replace

        plan = replace(plan, ctx=replace(plan.ctx, overwrite=True))
    if dry_run:
        if as_json:
            emit_json(plan_dict(plan))
        else:
            console.print(describe(plan), markup=False, highlight=False)
        return
    summary = _run(plan, executor, workers, scheduler, not fresh)
    if as_json:
        emit_json(summary)
    else:
        _print_summary(summary, plan.out_dir)
    code = int(summary.get("exit_code") or 0)
    if code:
        raise typer.Exit(code)


def _run(plan, executor: str, workers: int | None, scheduler: str | None, resume: bool) -> dict:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from texprep.batch import run_batch

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    # off when stderr is not a terminal: a finished transient bar still leaves a blank line there
    with Progress(*columns, console=err_console, transient=True, disable=not err_console.is_terminal) as bar:
        task = bar.add_task(f"{plan.name}: cells", total=len(plan.cells))

        def progress(done: int, total: int, record: dict) -> None:
            bar.update(task, completed=done, total=total, description=f"{plan.name}: {record.get('id', '')}")

        return run_batch(plan, executor=executor, workers=workers, scheduler=scheduler, resume=resume,
                         progress=progress)


def _print_summary(summary: dict, out_dir: Path) -> None:
    s = summary.get("summary", {})
    for cell in summary.get("cells", []):
        if cell.get("status") == "failed":
            err_console.print(f"failed: {cell['id']}: {cell.get('error')}", markup=False)
    console.print(
        f"{s.get('cells', 0)} cells: {s.get('ok', 0)} ok, {s.get('skipped', 0)} skipped (done before), "
        f"{s.get('failed', 0)} failed -> {Path(out_dir) / 'run.json'}",
        markup=False, highlight=False,
    )
