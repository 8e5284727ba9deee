"""`texprep demo`: run the main job on procedural samples and print what it made."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from texprep.cli.app import app, console, emit_json, handle_errors

EXAMPLES = """
Examples:

  texprep demo

  texprep demo -o /tmp/texprep-demo --json
"""


@app.command(epilog=EXAMPLES)
@handle_errors
def demo(
    output: Path = typer.Option(Path("texprep-demo"), "--output", "-o", help="Folder for the demo's outputs (texprep's: replaced whole, never a folder of yours)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace a demo folder of texprep's whose files were edited or another command wrote (files texprep did not write are never deleted)."),
) -> None:
    """Ingest a procedural pack, unwrap procedural models with every method, write .glb and a distortion report."""
    from texprep.demo import run_demo

    with console.status("demo", spinner="dots") as status:
        summary = run_demo(output, progress=lambda msg: status.update(msg), overwrite=overwrite)
    if as_json:
        emit_json(summary)
        return
    p = summary["pack"]
    console.print(f"pack {p['name']}: {', '.join(p['roles'])} at {p['resolution'][0]}x{p['resolution'][1]} -> {p['manifest']}", markup=False)
    table = Table(title="UV methods on the sample models (stretch and K: 1 is ideal)")
    for col in ("model", "method", "tris", "seams", "L2", "Linf", "K", "flips", "charts"):
        table.add_column(col, justify="left" if col in ("model", "method") else "right", no_wrap=True)
    for r in summary["results"]:
        if "error" in r:
            table.add_row(r["model"], r["method"], str(r["triangles"]), f"error: {r['error']}")
            continue
        table.add_row(
            r["model"], r["method"], str(r["triangles"]), str(r["seam_vertices"]), f"{r['l2_stretch']:.3f}",
            f"{r['linf_stretch']:.2f}", f"{r['angle_mean']:.3f}", str(r["flipped"]), str(r["charts"]),
        )
    console.print(table)
    n_glb = sum(1 for r in summary["results"] if "glb" in r)
    console.print(f"wrote {n_glb} .glb files to {Path(summary['out_dir']) / 'glb'}", markup=False)
    if summary.get("report"):
        console.print(f"distortion report: {summary['report']['html']}", markup=False)
    for note in summary.get("notes", ()):
        console.print(note, markup=False)
    failed = [r for r in summary["results"] if "error" in r]
    if failed:
        raise typer.Exit(1)
