"""`texprep ingest PACK -o OUT_DIR`: parse options, call ingest_pack, print one line."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, handle_errors
from texprep.cli.flags import flag_errors

# library parameter -> flag (library errors name parameters; the CLI speaks flags)
FLAGS = {"res": "--res", "normal_convention": "--normal-convention", "tile_size_m": "--tile-size-m",
         "max_pixels": "--max-pixels", "max_memory": "--max-memory"}

_HELP = """Ingest a PBR texture pack (a folder or a .zip) into canonical, glTF-ready maps.

Writes <name>_albedo, _normal (OpenGL), _arm (R=AO G=rough B=metal), _displacement (16-bit) and material.json into OUT_DIR atomically; a re-run on an unchanged pack does nothing.

\b
Example:
  texprep ingest textures/wood_cabinet_worn_long -o out/wood --tile-size-m 2
  texprep ingest Chainmail004_1K.zip -o out/chainmail --normal-convention dx --json
"""


@app.command("ingest", help=_HELP)
@handle_errors
def ingest(
    pack: Path = typer.Argument(..., help="Pack folder or .zip file."),
    out: Path = flags.output(..., aliases=("--out",), help="Output folder (replaced whole, atomically; only texprep's own earlier output is replaced)."),
    res: str | None = typer.Option(None, "--res", help="Resolution to use when a pack has several: 1k, 2048 or 1024x512."),
    normal_convention: str | None = typer.Option(None, "--normal-convention", help="gl or dx: override the guess from the file name."),
    tile_size_m: float | None = typer.Option(None, "--tile-size-m", help="Real-world size of one texture tile in metres."),
    max_pixels: int | None = typer.Option(None, "--max-pixels", help="Refuse images with more pixels than this (default 16384*16384)."),
    force: bool = typer.Option(False, "--force", help="Rewrite even when the output is up to date."),
    overwrite: bool = flags.overwrite(help="Replace an output folder of texprep's whose files were edited or another command wrote (files texprep did not write are never deleted)."),
    max_memory: str | None = typer.Option(None, "--max-memory", help="Peak memory the ingest may use, e.g. 8G or 512M (default 8G); checked from the headers before decoding."),
    as_json: bool = flags.as_json(help="Print material.json instead of the summary line."),
) -> None:
    from rich.markup import escape

    from texprep import registry
    from texprep.context import RunContext
    from texprep.ingest.budget import parse_size
    from texprep.ingest.imageio import DEFAULT_MAX_MEMORY
    from texprep.stages.material import IngestOptions

    with flag_errors(FLAGS):  # the options' own checks, named as this command's flags
        stage = registry.make("material.ingest", IngestOptions(
            pack=pack, out=str(out), res=res, normal_convention=normal_convention, tile_size_m=tile_size_m,
            max_pixels=max_pixels, force=force, max_memory=parse_size(max_memory, DEFAULT_MAX_MEMORY)))
        result = registry.run([stage], None, RunContext(overwrite=overwrite)).material
    manifest = dict(result.manifest)
    status = manifest.pop("status", "written")
    if as_json:
        emit_json(manifest)
        return
    w, h = result.resolution
    verb = "up to date" if status == "unchanged" else "ingested"
    extra = f", {len(manifest['left_out'])} left out" if manifest.get("left_out") else ""
    extra += "".join(f"; {a}" for a in manifest.get("assumed", []))  # guesses and defaults
    console.print(
        f"{verb}: [bold]{escape(result.name)}[/] {w}x{h} -> {escape(str(out))} ({', '.join(result.maps)}{extra})",
        highlight=False,
        soft_wrap=True,
    )
