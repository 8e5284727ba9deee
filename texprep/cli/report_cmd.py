"""`texprep report`: parse options, call texprep.report.run_report with a progress bar, one line."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, err_console, handle_errors
from texprep.cli.flags import flag_errors

FLAGS = {"methods": "--methods", "tile_size": "--tile-size"}  # library parameter -> flag

EXAMPLES = """
Examples:

  texprep report bunny.obj spot.obj -o out/report

  texprep report bust.obj --methods cylindrical,xatlas --tile-size 0.25 -o out/bust

  texprep report suzanne.obj --env ../shared/data/envmaps/venice_sunset_1k.hdr -o out/suzanne

  texprep report crowbar_01_1k.gltf --methods as-is,box --no-figures --json -o out/crowbar
"""


@app.command(epilog=EXAMPLES)
@handle_errors
def report(
    models: list[Path] = typer.Argument(..., help="Model files: OBJ, PLY, STL, OFF, glTF or GLB."),
    output: Path = flags.output(..., help="Report folder: report.json, report.md, report.html, images/ (texprep's: replaced whole, never a folder of yours)."),
    methods: str | None = typer.Option(
        None, "--methods", help="Comma list of spherical, cylindrical, box, xatlas, as-is, auto (default: the four projections, plus as-is for models with UVs)."
    ),
    pack: Path | None = flags.pack(help="Texture pack (raw or ingested): its name is recorded, its tile size used."),
    tile_size: float | None = flags.tile_size(help="World units one texture tile covers (default: pack's tile size, else 1.0)."),
    no_figures: bool = typer.Option(False, "--no-figures", help="Skip the matplotlib heat maps and bar chart (much faster)."),
    env: Path | None = flags.env(help="Environment of the pbr renders: an equirectangular .hdr/.exr or a cubemap folder (default: a generated sky)."),
    no_renders: bool = typer.Option(False, "--no-renders", help="Skip the pbr and checker renders and the screen-space metrics."),
    as_json: bool = flags.as_json(help="Print report.json to stdout."),
    overwrite: bool = flags.overwrite(help="Replace a report folder of texprep's whose files were edited or another command wrote (files texprep did not write are never deleted)."),
) -> None:
    """Unwrap each MODEL with each method, measure the distortion, write a JSON/Markdown/HTML report."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from texprep.context import RunContext
    from texprep.report import run_report

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    # off when stderr is not a terminal: a finished transient bar still leaves a blank line there
    with Progress(*columns, console=err_console, transient=True, disable=not err_console.is_terminal) as bar, \
            flag_errors(FLAGS):
        task = bar.add_task("starting", total=None)

        def progress(done: int, total: int, what: str) -> None:
            bar.update(task, description=what, completed=done, total=total or None)

        result = run_report(
            models, output, methods, pack=pack, tile_size=tile_size, figures=not no_figures, progress=progress,
            overwrite=overwrite, renders=not no_renders, env=env, ctx=RunContext(),  # the run settings: xatlas isolated, default timeout
        )
    if as_json:
        emit_json(result)
        return
    s = result["summary"]
    recs = ", ".join(f"{m['name']}: {m['recommendation']['method'] or '-'}" for m in result["models"])
    console.print(
        f"{s['models']} models x {len(result['methods'])} methods: {s['ok']} measured, {s['failed']} failed "
        f"-> {result['files']['html']} (recommended: {recs})",
        markup=False, highlight=False, soft_wrap=True,
    )
    note = (result.get("renders") or {}).get("note")
    if note:
        err_console.print(note, markup=False, highlight=False, soft_wrap=True)
