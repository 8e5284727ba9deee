"""`texprep transfer`: bake a glTF's maps onto new UVs (one atlas), run as the stage list
``load -> bake.transfer`` (texprep.stages.transfer)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import typer

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, handle_errors
from texprep.cli.flags import flag_errors

FLAGS = {"texel_density": "--texel-density", "max_size": "--max-size", "size": "--size", "padding": "--padding",
         "ao_rays": "--ao-rays", "ao_distance": "--ao-distance", "measure_size": "--measure-size", "method": "--method"}

EXAMPLES = """
Examples:

  texprep transfer ../shared/data/gltf-reference/DamagedHelmet.glb --method atlas -o helmet_atlas.glb

  texprep transfer CesiumMilkTruck.glb --method xatlas --size 2048 --padding 8 -o truck_one_material.glb --json

  texprep transfer metal_tool_chest_1k.gltf --bake-ao --ao-rays 64 -o chest_ao.glb

  texprep transfer CesiumMilkTruck.glb --web --max-texture 1024 -o truck.glb   # also writes truck.web.glb
"""


def web_name(output: Path) -> str:
    """The web glb's file name beside OUTPUT: truck.glb -> truck.web.glb."""
    return output.with_suffix(".web.glb").name


@app.command(epilog=EXAMPLES)
@handle_errors
def transfer(
    model: Path = typer.Argument(..., help="A textured glTF (.glb or .gltf)."),
    output: Path = typer.Option(..., "--output", "-o", help="Output .glb (never the input)."),
    method: str = typer.Option("atlas", "--method", "-m", help="atlas | xatlas | box | cylindrical | spherical (the new UVs)."),
    size: int | None = typer.Option(None, "--size", help="Atlas side in texels, a power of two (default: from the texel density)."),
    texel_density: float | None = typer.Option(None, "--texel-density", help="Texels per model unit (default: the model's median)."),
    max_size: int = typer.Option(2048, "--max-size", help="Largest atlas side the density may choose."),
    padding: int = typer.Option(8, "--padding", help="Texels between charts."),
    bake_ao: bool = typer.Option(False, "--bake-ao", help="Multiply the model's own ambient occlusion into the occlusion map."),
    ao_rays: int = typer.Option(64, "--ao-rays", help="AO: hemisphere directions (depth maps) per texel."),
    ao_distance: float | None = typer.Option(None, "--ao-distance", help="AO: occluders farther than this (model units) do not count (default: no limit, every occluder counts)."),
    no_measure: bool = typer.Option(False, "--no-measure", help="Skip rendering old vs new (6 views, pbr + normals)."),
    measure_size: int = typer.Option(384, "--measure-size", help="Pixels of the measuring renders."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output texprep did not write (never an input)."),
    web: bool = flags.web(help="Also write OUTPUT's web-ready version as OUTPUT with .web.glb (stage export.web; docs/web.md)."),
    meshopt: bool | None = flags.meshopt(),
    quantize: bool | None = flags.quantize(),
    textures: str | None = flags.textures(),
    max_texture: int | None = flags.max_texture(),
    lod: str | None = flags.lod(),
    as_json: bool = typer.Option(False, "--json", help="Print the summary (with the measured error) as JSON."),
) -> None:
    """Move MODEL's textures onto new UVs: every map rebaked into one atlas, materials merged, error measured."""
    from texprep import registry
    from texprep.context import RunContext
    from texprep.unwrap_job import literal, web_clause

    with flag_errors(FLAGS):
        stages = [registry.make("load", path=model),
                  registry.make("bake.transfer", method=method, size=size, texel_density=texel_density,
                                max_size=max_size, padding=padding, bake_ao=bake_ao, ao_rays=ao_rays,
                                ao_distance=ao_distance, measure=not no_measure, measure_size=measure_size)]
    with flag_errors(flags.WEB_FLAGS):
        web_opts = flags.web_options(web, meshopt=meshopt, quantize=quantize, textures=textures,
                                     max_texture=max_texture, lod=lod)
    if web_opts is not None:  # the transfer's several materials are in its file: optimize that
        stages.append(registry.make("export.web", name=literal(web_name(output)), source="written",
                                    **dataclasses.asdict(web_opts)))
    import tempfile

    with tempfile.TemporaryDirectory(prefix="texprep-") as tmp, console.status("transfer", spinner="dots") as status, \
            flag_errors(FLAGS):
        ctx = RunContext(out_dir=output.parent, name_template=literal(output.name), overwrite=overwrite,
                         cache_dir=Path(tmp), label=model.name, progress=lambda msg: status.update(msg))
        outputs = registry.run(stages, None, ctx).outputs
    summary = {**outputs.transfer, "web": outputs.web}
    if summary["web"]:
        summary["web_output"] = str(output.with_name(web_name(output)))
        head, *notes = summary["line"].split("\n")
        summary["line"] = "\n".join([head + web_clause(summary["web"]) + f" -> {web_name(output)} "
                                      f"({summary['web']['bytes'] / 1e6:.2f} MB)", *notes])
    if as_json:
        emit_json(summary)
        return
    console.print(summary["line"], markup=False, highlight=False)
