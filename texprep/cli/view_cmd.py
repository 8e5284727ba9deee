"""`texprep view`: serve the interactive page (WebGL2 on texprep's own shaders) on loopback."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli.app import app, handle_errors

EXAMPLES = """
Examples:

  texprep view

  texprep view ../shared/data/models/suzanne.obj ../shared/data/gltf-reference/DamagedHelmet.glb --pack ../shared/data/textures/metal_plate --env ../shared/data/envmaps/royal_esplanade_1k.hdr --open

  then open http://127.0.0.1:PORT/?model=suzanne&pack=metal_plate&env=royal_esplanade_1k&method=spherical&mode=checker
"""


@app.command(epilog=EXAMPLES)
@handle_errors
def view(
    models: list[Path] | None = typer.Argument(None, help="Model files (glTF/GLB with their UVs and material, OBJ, PLY, STL, OFF); none: the demo's procedural models."),
    pack: list[Path] | None = typer.Option(None, "--pack", help="A texture pack folder or .zip (raw or ingested); repeatable. Default: the sample pack for models without their own material."),
    env: list[Path] | None = typer.Option(None, "--env", help="An equirectangular .hdr/.exr or cubemap folder; repeatable. The generated sky is always offered."),
    method: list[str] | None = typer.Option(None, "--method", help="UV methods offered (as-is, spherical, cylindrical, box, atlas, xatlas); repeatable. Default: all."),
    port: int = typer.Option(0, "--port", help="TCP port (0: a free one)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind (loopback by default; anything else serves your network)."),
    open_browser: bool = typer.Option(False, "--open", help="Open the page in the default browser."),
    cache: Path | None = typer.Option(None, "--cache", help="Folder of prepared assets (default $TEXPREP_VIEW_CACHE, else $XDG_CACHE_HOME/texprep/view)."),
) -> None:
    """Serve a page to orbit, zoom and compare models x packs x UV methods under an environment; Ctrl-C stops it."""
    from texprep.view.run import run

    raise typer.Exit(run(models or [], pack or [], env or [], method or [], host=host, port=port,
                         open_browser=open_browser, cache=cache))
