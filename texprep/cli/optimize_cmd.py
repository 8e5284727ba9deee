"""`texprep optimize`: make any glb / gltf web-ready (meshopt, quantization, WebP/AVIF, LODs)."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, handle_errors
from texprep.cli.flags import flag_errors

FLAGS = {"meshopt": "--meshopt", "fallback": "--fallback", "quantize": "--quantize", "reorder": "--reorder", "filters": "--filters", "simplify_error": "--simplify-error",
         "textures": "--textures", "quality": "--quality", "normal_quality": "--normal-quality",
         "max_texture": "--max-texture", "lod": "--lod"}

EXAMPLES = """
Examples:

  texprep optimize ../shared/data/gltf-reference/DamagedHelmet.glb -o out/helmet.web.glb

  texprep optimize out/bust_baked.glb -o out/bust.web.glb --textures avif --max-texture 1024 --lod 0.5,0.25 --json

  texprep optimize crowbar_01_1k.gltf -o crowbar.glb --fallback --normal-quality 0
"""


@app.command(epilog=EXAMPLES)
@handle_errors
def optimize(
    model: Path = typer.Argument(..., help="Input .glb or .gltf (its .bin and images next to it)."),
    output: Path = typer.Option(..., "--output", "-o", help="Output .glb (never the input)."),
    meshopt: bool | None = flags.meshopt(help="EXT_meshopt_compression streams (meshoptimizer); default on."),
    fallback: bool = typer.Option(False, "--fallback", help="meshopt's fallback form: plain data kept, the extension only used."),
    quantize: bool | None = flags.quantize(help="KHR_mesh_quantization: 16-bit positions and UVs, 8-bit normals and tangents; default on."),
    reorder: bool = typer.Option(True, "--reorder/--no-reorder", help="Vertex-cache and vertex-fetch order before encoding."),
    filters: bool = typer.Option(True, "--filters/--no-filters", help="Normals and tangents through meshopt's OCTAHEDRAL filter."),
    simplify_error: float = typer.Option(1e-4, "--simplify-error", help="Drop triangles while the surface moves less than this fraction of its extent; 0: keep all."),
    textures: str | None = flags.textures(help="webp (EXT_texture_webp) | avif (EXT_texture_avif) | png | keep; default webp."),
    quality: int = typer.Option(80, "--quality", help="Lossy quality 1..100 of colour and data maps."),
    normal_quality: int = typer.Option(80, "--normal-quality", help="Quality 1..100 of normal maps; 0: lossless."),
    max_texture: int | None = flags.max_texture(help="Longest texture side in pixels (resized in linear light, power-of-two sides)."),
    lod: str | None = flags.lod(help="Simplified levels as ratios of the triangles, e.g. 0.5,0.25 (MSFT_lod)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output that is not texprep's own (never an input)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary (sizes, errors, LOD figures) as JSON."),
) -> None:
    """Rewrite MODEL as a web-ready .glb and print its size before and after."""
    import dataclasses

    from texprep.web.options import WebOptions

    with flag_errors(FLAGS):  # the flags shared with unwrap / bake / transfer --web: texprep/cli/flags.py
        options = flags.web_options(True, meshopt=meshopt, quantize=quantize, textures=textures,
                                    max_texture=max_texture, lod=lod, fallback=fallback, reorder=reorder,
                                    filters=filters, simplify_error=simplify_error or None, quality=quality,
                                    normal_quality=normal_quality or None)
        web = {f.name: getattr(options, f.name) for f in dataclasses.fields(WebOptions)}
        summary = optimize_stages_run(model, output, overwrite=overwrite, **web)
    if as_json:
        emit_json(summary)
        return
    console.print(summary["line"], markup=False, highlight=False)


def optimize_stages_run(model: Path, output: Path, *, overwrite: bool, **web) -> dict:
    """The stage list ``[web.optimize]`` through registry.run; its summary (Asset.outputs.web)."""
    import os

    from texprep import registry
    from texprep.context import RunContext
    from texprep.ownership import check_output_file, sha256_file
    from texprep.stages.optimize import OptimizeOptions
    from texprep.unwrap_job import literal

    stage = registry.make("web.optimize", OptimizeOptions(path=model, name=literal(Path(output).name), **web))
    if Path(output).suffix.lower() != ".glb":
        from texprep.errors import InputError

        raise InputError("output must be a .glb file", output)
    check_output_file(output, "optimize", inputs=[model], overwrite=overwrite)  # the command's wording first
    # an earlier `texprep optimize` output (its stamp proven just now) is the run's to replace
    owned = {os.path.abspath(output): sha256_file(output)} if Path(output).is_file() and not overwrite else {}
    ctx = RunContext(out_dir=Path(output).parent, overwrite=overwrite, label=Path(model).name)
    return registry.run([stage], None, ctx, owned=owned).outputs.web
