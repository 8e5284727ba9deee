"""`texprep bake`: unwrap, subdivide, displace by the pack's height map, write a full PBR .glb."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, handle_errors
from texprep.cli.flags import flag_errors
from texprep.errors import InputError

# library parameter -> this command's flag (library errors name parameters; docs/stages.md)
FLAGS = {"level": "--subdivide", "max_faces": "--max-faces", "scale": "--displacement-scale",
         "midlevel": "--midlevel", "texels_per_vertex": "--texels-per-vertex", "scheme": "--scheme",
         "max_size": "--max-texture", "format": "--texture-format", "quality": "--texture-quality",
         **flags.AO_FLAGS}

EXAMPLES = """
Examples:

  texprep bake max-planck.obj --pack textures/metal_plate -o out/max-planck.glb

  texprep bake sphere.ply --pack textures/denim_fabric --method spherical --subdivide 2 --scheme loop -o sphere.glb

  texprep bake bust.obj --pack textures/rusty_metal_05 --bake-ao --ao-rays 64 -o bust_ao.glb

  texprep bake bust.obj --pack out/wood --max-faces 500000 --displacement-scale 0.01 --texture-format webp --json

  texprep bake spot.obj --pack textures/denim_fabric --web --textures avif --lod 0.5 -o out/spot.web.glb
"""


def _level(text: str) -> int | str:
    if text == "auto":
        return text
    try:
        return int(text)
    except ValueError:
        raise InputError(f"--subdivide takes auto or a whole number, got {text!r}") from None


@app.command(epilog=EXAMPLES)
@handle_errors
def bake(
    model: Path = typer.Argument(..., help="Model file: OBJ, PLY, STL, OFF, glTF or GLB."),
    pack: Path | None = flags.pack(help="Texture pack (raw or ingested); omitted: a glTF model's own material."),
    method: str = flags.method("atlas", help="auto | spherical | cylindrical | box | atlas | xatlas | as-is."),
    subdivide: str = typer.Option("auto", "--subdivide", help="auto (from texel density) or a number of levels (x4 faces each)."),
    scheme: str = typer.Option("midpoint", "--scheme", help="midpoint (flat) | loop (smooth)."),
    max_faces: int | None = typer.Option(None, "--max-faces", help="Cap for auto (default 1000000); an error if a number level exceeds it."),
    texels_per_vertex: float = typer.Option(4.0, "--texels-per-vertex", help="auto: one vertex per this many texels of the displacement map."),
    scale: float | None = typer.Option(None, "--displacement-scale", help="Model units per unit of height (default: manifest, else 2 percent of a tile)."),
    midlevel: float | None = typer.Option(None, "--midlevel", help="Height that stays in place, 0..1 (default: manifest, else 0.5)."),
    scale_with_repeat: bool = typer.Option(False, "--scale-with-repeat", help="Divide the scale by the projection's --repeat."),
    max_texture: int = flags.max_texture(2048, help="Longest texture side in pixels (larger maps are resized; the web output's too)."),
    texture_format: str | None = typer.Option(None, "--texture-format", help="png | jpeg | webp (EXT_texture_webp); default: as ingested."),
    texture_quality: int = typer.Option(90, "--texture-quality", help="jpeg / webp quality 1..100."),
    quantize: bool = flags.quantize(True, help="KHR_mesh_quantization: 16-bit positions and UVs, 8-bit normals and tangents (docs/gltf.md; the web output's too)."),
    web: bool = flags.web(),
    meshopt: bool | None = flags.meshopt(),
    textures: str | None = flags.textures(),
    lod: str | None = flags.lod(),
    bake_ao: bool = flags.bake_ao(),
    ao_rays: int = flags.ao_rays(),
    ao_distance: float | None = flags.ao_distance(),
    output: Path | None = flags.output(None, help="Output .glb (default: MODEL.baked.glb)."),
    overwrite: bool = flags.overwrite(help="Replace an existing output that is not texprep's own (never an input)."),
    as_json: bool = flags.as_json(help="Print the summary as JSON."),
) -> None:
    """Unwrap MODEL, subdivide it, displace it by the pack's height map and write a PBR .glb."""
    from texprep.bake_job import bake_file
    from texprep.context import RunContext

    out = output or Path(model).with_suffix(".baked.glb")
    with flag_errors(FLAGS):
        sub = {"level": _level(subdivide), "scheme": scheme, "max_faces": max_faces,
               "texels_per_vertex": texels_per_vertex}
        disp = {"scale": scale, "midlevel": midlevel, "scale_with_repeat": scale_with_repeat}
        ao = flags.ao_options(bake_ao, ao_rays, ao_distance)
    with flag_errors({**flags.WEB_FLAGS, **FLAGS}):  # --quantize / --max-texture are the glb's own too
        web_opts = flags.web_options(web, own=False, meshopt=meshopt, quantize=quantize, textures=textures,
                                     max_texture=max_texture, lod=lod)
    with console.status("baking", spinner="dots") as status, flag_errors(FLAGS):
        summary = bake_file(model, out, pack=pack, method=method, subdivide=sub, displace=disp,
                            max_texture=max_texture, texture_format=texture_format, texture_quality=texture_quality,
                            quantize=quantize, overwrite=overwrite, progress=lambda msg: status.update(msg), ctx=RunContext(),
                            web=web_opts, ao=ao)
    if as_json:
        emit_json(summary)
        return
    console.print(summary["line"], markup=False, highlight=False)
