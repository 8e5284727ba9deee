"""`texprep render`: draw a model (PBR, checker, heat maps, density, seams, normals, tangents) to PNG."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, handle_errors
from texprep.cli.flags import flag_errors

FLAGS = {"views": "--view", "modes": "--mode", "size": "--size", "turntable": "--turntable", "fov": "--fov", "exposure": "--exposure",
         "samples": "--samples", "supersample": "--supersample", "reflections": "--reflections", "azimuth": "--azimuth", "elevation": "--elevation", "distance": "--distance",
         "light_dir": "--light-dir", "light_color": "--light-color", "light_intensity": "--light-intensity"}

EXAMPLES = """
Examples:

  texprep render ../shared/data/gltf-reference/DamagedHelmet.glb --env ../shared/data/envmaps/venice_sunset_1k.hdr -o helmet.png

  texprep render out/suzanne.glb --mode checker --view front --size 512 -o suzanne_checker.png --json

  texprep render out/suzanne.glb --turntable 12 -o spin.png

  texprep render out/suzanne.glb --azimuth 120 --elevation 10 --distance 2.5 -o orbit.png

  texprep render helmet.glb --env sunset.hdr --supersample 4 --samples 0 --reflections -o helmet_hq.png
"""


def _triple(text: str, name: str) -> tuple[float, float, float]:
    from texprep.errors import InputError

    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{name} must be three numbers separated by commas, got {text!r}") from None
    return x, y, z


@app.command(epilog=EXAMPLES)
@handle_errors
def render(
    model: Path = typer.Argument(..., help="Model file: glTF/GLB (with its material), OBJ, PLY, STL or OFF."),
    output: Path = flags.output(..., help="Output .png (a turntable writes OUT_000.png, OUT_001.png, ... and an animated OUT.webp)."),
    env: Path | None = flags.env(help="Equirectangular .hdr/.exr, or a folder of six cubemap faces (posx/negx/... or px/nx/...); default: a generated sky."),
    view: str = typer.Option("three-quarter", "--view", help="front | back | left | right | top | bottom | three-quarter"),
    mode: str = typer.Option("pbr", "--mode", help="pbr | checker | stretch | angle | area | density | seams | normals | tangents"),
    size: int = typer.Option(1024, "--size", help="Width and height in pixels."),
    turntable: int = typer.Option(0, "--turntable", help="Render N frames around the model instead of one."),
    azimuth: float | None = typer.Option(None, "--azimuth", help="Orbit azimuth in degrees (0 looks from +z, 90 from +x); default: the view's."),
    elevation: float | None = typer.Option(None, "--elevation", help="Orbit elevation in degrees, -90..90; default: the view's."),
    distance: float | None = typer.Option(None, "--distance", help="Camera distance in model radii (> 1); default: the model just fits."),
    fov: float = typer.Option(35.0, "--fov", help="Vertical field of view in degrees."),
    exposure: float = typer.Option(1.0, "--exposure", help="Linear exposure before tone mapping."),
    light_dir: str = typer.Option("-0.5,-1,-0.4", "--light-dir", help="Direction the sun's light travels, x,y,z (y up)."),
    light_color: str = typer.Option("1,0.97,0.92", "--light-color", help="The sun's linear colour, r,g,b."),
    light_intensity: float = typer.Option(2.0, "--light-intensity", help="The sun's intensity (0: image-based light only)."),
    samples: int = typer.Option(4, "--samples", help="Multisampling: 0, 1, 2, 4, 8 or 16."),
    supersample: int = typer.Option(1, "--supersample", help="Draw at K x the size, each pixel the mean of K x K shaded samples (1-4; K² the time). With K > 1, --samples 0 shades every sample."),
    reflections: bool = typer.Option(False, "--reflections/--no-reflections", help="pbr: surfaces reflect the model itself, not only the environment (screen-space rays: one mirror ray a pixel, with --supersample > 1 four through each sample's lobe)."),
    overwrite: bool = flags.overwrite(help="Replace existing PNGs (never an input)."),
    as_json: bool = flags.as_json(help="Print the summary and the screen-space metrics as JSON."),
) -> None:
    """Render MODEL headless (EGL) to a PNG; --json adds the distortion measured on screen."""
    from texprep.render.camera import Camera
    from texprep.render.job import render_file
    from texprep.render.scene import Light, RenderOptions

    with flag_errors(FLAGS):  # the stage list load -> render (texprep.render.job.render_stages)
        named = Camera.view(view, fov)
        camera = Camera(named.azimuth if azimuth is None else azimuth, named.elevation if elevation is None else elevation,
                        distance, fov)
        light = Light(_triple(light_dir, "light_dir"), _triple(light_color, "light_color"), light_intensity)
        options = RenderOptions(mode=mode, size=size, camera=camera, light=light, exposure=exposure, samples=samples,
                                supersample=supersample, reflections=reflections)
        summary = render_file(model, output, options, env=env, turntable=turntable, overwrite=overwrite,
                              metrics=as_json, view=view)
    if as_json:
        emit_json(summary)
        return
    console.print(summary["line"], markup=False, highlight=False)
