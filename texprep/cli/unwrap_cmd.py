"""`texprep unwrap`: parse options, run texprep.unwrap_job's stage list, print one line."""

from __future__ import annotations

from pathlib import Path

import typer

from texprep.cli import flags
from texprep.cli.app import app, console, emit_json, handle_errors
from texprep.cli.flags import flag_errors
from texprep.errors import InputError

# library parameter -> this command's flag (library errors name parameters; docs/stages.md)
FLAGS = {"tile_size": "--tile-size", "texels_per_unit": "--texels-per-unit", "repeat": "--repeat", "axis": "--axis", "center": "--center",
         "caps": "--caps", "uv_space": "--uv-space", "xatlas options": "xatlas options (--resolution, "
         "--padding, --texels-per-unit, --max-chart-area, --xatlas-opt)",
         "atlas options": "atlas options (--resolution, --padding, --texels-per-unit, --atlas-opt)",
         "the atlas method": "--method atlas",
         "the xatlas method": "--method xatlas", "the cylindrical method": "--method cylindrical",
         "the spherical and cylindrical methods": "--method spherical or cylindrical", **flags.AO_FLAGS}

EXAMPLES = """
Examples:

  texprep unwrap bust.obj --method atlas

  texprep unwrap bust.obj --method atlas --uv-space atlas --resolution 2048 --padding 4 --atlas-opt max_l2=1.004

  texprep unwrap bust.obj --method xatlas

  texprep unwrap bust.obj --method xatlas --resolution 2048 --padding 4 --xatlas-opt max_iterations=4

  texprep unwrap bust.obj --method cylindrical --caps --tile-size 0.25 -o bust.glb

  texprep unwrap sphere.ply --method spherical --repeat 4 --pack out/metal_plate --json

  texprep unwrap bust.obj --method atlas --pack out/metal_plate --web --lod 0.5,0.25 -o bust.web.glb
  texprep unwrap chest.obj --method box --pack textures/rusty_metal_05 --bake-ao --ao-rays 32
"""


def _center(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 3:
        raise InputError(f"--center takes x,y,z (three numbers), got {text!r}")
    return vals  # type: ignore[return-value]


def _key_value(text: str) -> tuple[str, object]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise InputError(f"--xatlas-opt takes KEY=VALUE, got {text!r}")
    low = raw.strip().lower()
    if low in ("true", "false"):
        return key.strip(), low == "true"
    for kind in (int, float):
        try:
            return key.strip(), kind(raw)
        except ValueError:
            pass
    raise InputError(f"--xatlas-opt {key}: {raw!r} is not a number or true/false")


@app.command(epilog=EXAMPLES)
@handle_errors
def unwrap(
    model: Path = typer.Argument(..., help="Model file: OBJ, PLY, STL, OFF, glTF or GLB."),
    method: str = flags.method("spherical", help="spherical | cylindrical | box | atlas (fast charts) | xatlas | as-is (keep the file's UVs and material) | auto (lowest L2 stretch)"),
    output: Path | None = flags.output(None, help="Output .glb (default: MODEL with .glb; MODEL.texprep.glb for a .glb MODEL)."),
    overwrite: bool = flags.overwrite(help="Replace an existing output that is not texprep's own earlier unwrap output (never an input)."),
    pack: Path | None = flags.pack(help="Texture pack (raw or ingested) to bake in as the material."),
    tile_size: float | None = flags.tile_size(help="World units one texture tile covers (default: pack's tile size, else 1.0)."),
    repeat: float | None = typer.Option(None, "--repeat", help="Repeat the pattern N times around (spherical/cylindrical); overrides --tile-size."),
    axis: str = typer.Option("auto", "--axis", help="Projection axis: auto (principal axis) | x | y | z."),
    center: str | None = typer.Option(None, "--center", help="Projection centre x,y,z (default: bounding-box centre)."),
    caps: bool = typer.Option(False, "--caps", help="Cylindrical: project faces facing along the axis planarly as their own charts."),
    resolution: int = typer.Option(0, "--resolution", help="atlas/xatlas: atlas resolution in texels (0: automatic)."),
    padding: int = typer.Option(0, "--padding", help="atlas/xatlas: texels between charts."),
    texels_per_unit: float = typer.Option(0.0, "--texels-per-unit", help="atlas/xatlas: texels per world unit (0: automatic)."),
    max_chart_area: float = typer.Option(0.0, "--max-chart-area", help="xatlas: largest chart area in world units squared (0: no limit)."),
    xatlas_opt: list[str] = typer.Option([], "--xatlas-opt", help="xatlas: any other chart/pack option as KEY=VALUE (repeatable), e.g. max_iterations=4."),
    atlas_opt: list[str] = typer.Option([], "--atlas-opt", help="atlas: a chart option as KEY=VALUE (repeatable): max_l2, max_linf, min_fill, max_angle, faces_per_seed."),
    uv_space: str = typer.Option("tiles", "--uv-space", help="atlas/xatlas: 'tiles' (world scale, tiling textures) or 'atlas' (0..1, for baking)."),
    no_tangents: bool = typer.Option(False, "--no-tangents", help="Skip MikkTSpace tangents."),
    report: bool = typer.Option(False, "--report", help="Also print the headline distortion numbers."),
    web: bool = flags.web(),
    meshopt: bool | None = flags.meshopt(),
    quantize: bool | None = flags.quantize(),
    textures: str | None = flags.textures(),
    max_texture: int | None = flags.max_texture(),
    lod: str | None = flags.lod(),
    bake_ao: bool = flags.bake_ao(),
    ao_rays: int = flags.ao_rays(),
    ao_distance: float | None = flags.ao_distance(),
    as_json: bool = flags.as_json(help="Print the summary as JSON."),
) -> None:
    """Give MODEL UVs (with seams split), MikkTSpace tangents and an optional material; write a .glb
    (with --web or any web flag: the web-ready .glb, docs/web.md)."""
    from texprep.context import RunContext
    from texprep.unwrap_job import unwrap_file

    with flag_errors(FLAGS):
        opts = _options(method, tile_size, repeat, axis, center, caps, resolution, padding, texels_per_unit,
                        max_chart_area, xatlas_opt, uv_space, atlas_opt)
        ao = flags.ao_options(bake_ao, ao_rays, ao_distance)
    with flag_errors(flags.WEB_FLAGS):
        web_opts = flags.web_options(web, meshopt=meshopt, quantize=quantize, textures=textures,
                                     max_texture=max_texture, lod=lod)
    from texprep.unwrap_job import default_output

    out = output or default_output(model)
    with console.status("unwrapping", spinner="dots") as status, flag_errors(FLAGS):
        summary = unwrap_file(
            model, out, opts, pack=pack, tile_size_given=tile_size is not None, tangents=not no_tangents,
            progress=lambda msg: status.update(msg), overwrite=overwrite, ctx=RunContext(),
            measure="full" if as_json or report else "line",  # the plain line prints L2 and flips only
            web=web_opts,
            ao=ao,
        )
    if as_json:
        emit_json(summary)
        return
    console.print(summary["line"], markup=False, highlight=False)
    if report and summary.get("metrics"):
        m = summary["metrics"]
        console.print(
            f"L2 {m['l2_stretch']:.4f}  Linf {m['linf_stretch']:.3f}  mean K {m['angle']['mean']:.3f}  "
            f"flips {m['flipped_faces']}  charts {m['charts']}  seam length {m['seam_length']:.3f}",
            markup=False, highlight=False,
        )


def _options(method, tile_size, repeat, axis, center, caps, resolution, padding, texels_per_unit,
             max_chart_area, xatlas_opt, uv_space, atlas_opt=()):
    """The UnwrapOptions the flags ask for (errors name parameters; the caller maps them to flags)."""
    from texprep.geometry.unwrap import UnwrapOptions

    xopts = aopts = None
    if method in ("atlas", "auto") and (max_chart_area or xatlas_opt):
        raise InputError("xatlas options apply to the xatlas method only, not " + method)
    if method in ("atlas", "auto") or atlas_opt:  # packing flags go to the atlas method's packer
        from texprep.geometry.atlas import AtlasOptions

        packing = {"resolution": resolution, "texels_per_unit": texels_per_unit}
        if padding:
            packing["padding"] = padding
        aopts = AtlasOptions.from_kwargs(**packing, **dict(_key_value(kv) for kv in atlas_opt))
        resolution = padding = 0
        texels_per_unit = 0.0
    given = resolution != 0 or padding != 0 or texels_per_unit != 0.0 or max_chart_area != 0.0 or xatlas_opt
    # auto runs xatlas too; for any other method UnwrapOptions rejects the given xatlas options
    if method in ("xatlas", "auto") or given:
        from texprep.geometry.xatlas_unwrap import XatlasOptions

        xopts = XatlasOptions.from_kwargs(
            resolution=resolution, padding=padding, texels_per_unit=texels_per_unit, max_chart_area=max_chart_area,
            **dict(_key_value(kv) for kv in xatlas_opt),
        )
    return UnwrapOptions(
        method=method,
        tile_size=1.0 if tile_size is None else tile_size,
        repeat=repeat,
        axis=axis,
        center=_center(center),
        caps=caps,
        xatlas=xopts,
        atlas=aopts,
        uv_space=uv_space,
    )
