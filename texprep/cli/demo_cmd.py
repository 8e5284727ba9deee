"""`texprep demo`: run the main job on procedural samples and print what it made."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, err_console, handle_errors

EXAMPLES = """
Examples:

  texprep demo

  texprep demo -o /tmp/texprep-demo --json

Runs the recipes pipelines/demo.toml, demo-bake.toml, demo-transfer.toml and demo-web.toml
(shipped in the package) through run_batch: the same as
  texprep run pipelines/demo.toml -o texprep-demo
  texprep run pipelines/demo-bake.toml -o texprep-demo/bake      (and so on: docs/recipes.md)
then writes texprep-demo/index.html linking every picture.
Exit codes: 0 every cell ok, 4 some cells failed, 2 bad input (the output folder).
"""


@app.command(epilog=EXAMPLES)
@handle_errors
def demo(
    output: Path = flags.output(Path("texprep-demo"), help="Folder for the demo's outputs (a batch output folder: a second demo resumes; a user's files are never replaced)."),
    as_json: bool = flags.as_json(help="Print the summary as JSON."),
    overwrite: bool = flags.overwrite(help="Replace files at the demo's output paths that texprep cannot prove it wrote (never through a symlink; docs/safety.md)."),
) -> None:
    """Ingest a procedural pack, unwrap procedural models with every method, bake, transfer, export for the web: .glb, pictures, a report."""
    from texprep.demo import run_demo

    with console.status("demo", spinner="dots") as status:
        summary = run_demo(output, progress=lambda msg: status.update(msg), overwrite=overwrite)
    if as_json:
        emit_json(summary)
        if summary["exit_code"]:
            raise typer.Exit(summary["exit_code"])
        return
    p = summary["pack"]
    console.print(f"pack {p['name']}: {', '.join(p['roles'])} at {p['resolution'][0]}x{p['resolution'][1]} -> {p['manifest']}", markup=False)
    table = Table(title="UV methods on the sample models (stretch and K: 1 is ideal)")
    for col in ("model", "method", "tris", "seams", "L2", "Linf", "K", "flips", "charts"):
        table.add_column(col, justify="left" if col in ("model", "method") else "right", no_wrap=True)
    for r in summary["results"]:
        if "error" in r:
            table.add_row(r["model"], r["method"], "", f"error: {r['error']}")
            continue
        table.add_row(
            r["model"], r["method"], str(r["triangles"]), str(r["seam_vertices"]), f"{r['l2_stretch']:.3f}",
            f"{r['linf_stretch']:.2f}", f"{r['angle_mean']:.3f}", str(r["flipped"]), str(r["charts"]),
        )
    console.print(table)
    out = Path(summary["out_dir"])
    n_glb = sum(1 for r in summary["results"] if "glb" in r)
    console.print(f"wrote {n_glb} .glb files to {out / 'glb'}", markup=False)
    if summary.get("sheets"):
        console.print(f"contact sheets (methods x views, pbr and checker): {len(summary['sheets'])} in {out / 'sheets'}", markup=False)
    for step in summary.get("steps", ()):
        if "error" in step:
            continue
        what = ", ".join(Path(g).name for g in step["glbs"]) or "pictures"
        console.print(f"{step['name']}: {what} and {len(step['pictures'])} pictures in {step['folder']}", markup=False)
    if summary.get("report"):
        console.print(f"distortion report: {summary['report']['html']}", markup=False)
    if summary.get("index"):
        console.print(f"every picture on one page: {summary['index']}", markup=False)
    baked = [g for s in summary.get("steps", ()) for g in s["glbs"] if g.endswith("_displaced.glb")]
    glb = next(iter(baked), None) or next((r["glb"] for r in summary["results"] if "glb" in r), None)
    if glb:
        console.print(f"orbit a model in the browser: texprep view {glb}", markup=False)
    for note in summary.get("notes", ()):
        console.print(note, markup=False)
    for r in summary["results"]:
        if "error" in r:
            err_console.print(f"failed: {r['model']} {r['method']}: {r['error']}", markup=False, highlight=False)
    for step in summary.get("steps", ()):
        if "error" in step:
            err_console.print(f"failed: {step['recipe']}: {step['error']}", markup=False, highlight=False)
    if summary["exit_code"]:
        raise typer.Exit(summary["exit_code"])  # 4: some cells failed (their rows say why)
