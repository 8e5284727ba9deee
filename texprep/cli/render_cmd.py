"""`texprep render`: draw a model (PBR, checker, heat maps, density, seams, normals, tangents) to PNG."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli.app import app, console, emit_json, handle_errors
from texprep.cli.flags import flag_errors

FLAGS = {"size": "--size", "turntable": "--turntable", "fov": "--fov",
         "exposure": "--exposure", "samples": "--samples"}

EXAMPLES = """
Examples:

  texprep render ../shared/data/gltf-reference/DamagedHelmet.glb --env ../shared/data/envmaps/venice_sunset_1k.hdr -o helmet.png

  texprep render out/suzanne.glb --mode checker --view front --size 512 -o suzanne_checker.png --json

  texprep render out/suzanne.glb --turntable 12 -o spin.png
"""


@app.command(epilog=EXAMPLES)
@handle_errors
def render(
    model: Path = typer.Argument(..., help="Model file: glTF/GLB (with its material), OBJ, PLY, STL or OFF."),
    output: Path = typer.Option(..., "--output", "-o", help="Output .png (a turntable writes OUT_000.png, OUT_001.png, ... and an animated OUT.webp)."),
    env: Path | None = typer.Option(None, "--env", help="Equirectangular .hdr/.exr, or a folder of six cubemap faces (posx/negx/... or px/nx/...); default: a generated sky."),
    view: str = typer.Option("three-quarter", "--view", help="front | back | left | right | top | bottom | three-quarter"),
    mode: str = typer.Option("pbr", "--mode", help="pbr | checker | stretch | angle | area | density | seams | normals | tangents"),
    size: int = typer.Option(1024, "--size", help="Width and height in pixels."),
    turntable: int = typer.Option(0, "--turntable", help="Render N frames around the model instead of one."),
    fov: float = typer.Option(35.0, "--fov", help="Vertical field of view in degrees."),
    exposure: float = typer.Option(1.0, "--exposure", help="Linear exposure before tone mapping."),
    samples: int = typer.Option(4, "--samples", help="Multisampling: 0, 1, 2, 4, 8 or 16."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing PNGs (never an input)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary and the screen-space metrics as JSON."),
) -> None:
    """Render MODEL headless (EGL) to a PNG; --json adds the distortion measured on screen."""
    from texprep.render.camera import Camera
    from texprep.render.job import render_file
    from texprep.render.scene import RenderOptions

    with flag_errors(FLAGS):
        options = RenderOptions(mode=mode, size=size, camera=Camera.view(view, fov), exposure=exposure, samples=samples)
        summary = render_file(model, output, options, env=env, turntable=turntable, overwrite=overwrite,
                              metrics=as_json)
    if as_json:
        emit_json(summary)
        return
    console.print(summary["line"], markup=False, highlight=False)
