"""`texprep unwrap` as a library call: model file (+ pack) -> .glb, with a summary dict."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from texprep.errors import InputError
from texprep.geometry.unwrap import AS_IS, UnwrapOptions, unwrap
from texprep.geometry.validate import check_unwrappable
from texprep.types import Asset, MaterialPack


def resolve_pack(pack: str | Path, workdir: Path) -> MaterialPack:
    """An ingested pack (has material.json) as is; a raw pack or .zip is ingested into workdir."""
    from texprep.ingest import ingest_pack, load_pack

    pack = Path(pack)
    if (pack / "material.json").is_file():
        return load_pack(pack)
    return ingest_pack(pack, workdir / "pack")


def default_output(model: str | Path) -> Path:
    """MODEL with .glb, or MODEL.texprep.glb when that would be the model itself."""
    model = Path(model)
    out = model.with_suffix(".glb")
    return model.with_suffix(".texprep.glb") if out.name == model.name else out


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.0f} kB"


def _tris(n: int) -> str:
    return f"{n / 1000:.0f}k tris" if n >= 10000 else f"{n} tris"


def unwrap_file(
    model: str | Path,
    out: str | Path,
    options: UnwrapOptions,
    *,
    pack: str | Path | None = None,
    tile_size_given: bool = True,
    report: bool = False,
    progress: Callable[[str], None] | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Load ``model``, unwrap it with ``options``, write ``out`` (.glb); return a summary.

    An existing ``out`` is replaced only if it is texprep's unedited unwrap output or
    ``overwrite`` is set, and never if it is ``model`` or ``pack`` (docs/safety.md).
    """
    from texprep.geometry.io import load_mesh
    from texprep.gltf import write_glb
    from texprep.ownership import check_output_file

    model, out = Path(model), Path(out)
    if out.suffix.lower() != ".glb":
        raise InputError("output must be a .glb file", out)
    # before the work: never over an input, a user's file or an unwritable place (docs/safety.md)
    check_output_file(out, "unwrap", inputs=[model, *([pack] if pack is not None else [])], overwrite=overwrite)
    say = progress or (lambda _msg: None)
    say("loading")
    mesh = load_mesh(model)
    check_unwrappable(mesh, model)  # one rule for every method: exit 2, "nothing to unwrap"
    if options.method == AS_IS and mesh.uvs is None:
        raise InputError("model has no UVs, so there is nothing to keep as-is; pick a projection", model)
    notes: list[str] = []
    with tempfile.TemporaryDirectory(prefix="texprep-") as tmp:
        material = None
        if pack is None:  # keep the file's own material where its UVs allow (docs/unwrap.md)
            from texprep.gltf.source_material import read_source_material

            source = read_source_material(model, Path(tmp), own_uvs=options.method == AS_IS)
            if source is not None:
                material = source.pack
                notes += [source.note] if source.note else []
        if pack is not None:
            say("reading pack")
            material = resolve_pack(pack, Path(tmp))
            if not tile_size_given and material.tile_size_m:
                options = replace(options, tile_size=float(material.tile_size_m))
            width, height = material.resolution
            if width and height and width != height:  # a non-square tile: keep its texels square
                options = replace(options, texel_aspect=width / height)
        say(f"unwrapping ({options.method})")
        options = replace(options, label=options.label or model.name)
        asset = unwrap(Asset(mesh=mesh, material=material), options=options)
        say("writing glb")
        write_glb(asset, out, command="unwrap")
    stats = dict(asset.meta["uv_stats"])
    metrics, seams, warning = _measure_written(mesh, asset, options)
    summary = {
        "model": str(model),
        "output": str(out),
        "method": asset.meta["method"],
        "requested_method": options.method,
        "triangles": mesh.n_faces,
        "source_vertices": mesh.n_vertices,
        "vertices": asset.mesh.n_vertices,
        "seam_vertices": seams,
        "charts": metrics["charts"] if metrics else None,
        "tile_size": options.tile_size,
        "texel_aspect": options.texel_aspect,
        "bytes": out.stat().st_size,
        "uv_stats": stats,
        "material": material.name if material is not None else None,
        "metrics": metrics,
        "warnings": [w for w in (warning, *notes) if w],
    }
    method_text = asset.meta["method"]
    if options.method == "auto":
        method_text = f"auto -> {method_text} (lowest L2 stretch)"
    summary["line"] = (
        f"{model.name} ({_tris(mesh.n_faces)}) -> {out.name} ({_size(summary['bytes'])}), "
        f"{method_text}, {summary['seam_vertices']} seam vertices"
        + (f"; {warning}" if warning else "")
        + "".join(f"\n{n}" for n in notes)
    )
    return summary


# the summary line warns above these (docs/unwrap.md, "Warnings")
WARN_L2 = 3.0  # L2 stretch: texels on average about 3x off the ideal scale somewhere
WARN_FLIPPED = 0.01  # fraction of faces whose UVs are mirrored against their chart


def _measure_written(mesh, asset: Asset, options: UnwrapOptions) -> tuple[dict | None, int, str | None]:
    """Metrics, seam vertices and a quality warning of the mesh exactly as the .glb stores it."""
    from texprep.geometry.layout import as_written
    from texprep.metrics.charts import seam_vertex_count
    from texprep.metrics.distortion import measure

    out = asset.mesh
    pos, uv = as_written(out.positions, out.uvs)
    seams = seam_vertex_count(pos, uv, out.indices)
    try:
        metrics = measure(pos, out.indices, uv, texel_aspect=options.texel_aspect)
    except InputError as exc:  # e.g. every face lost its UV area: say so, the glb is written
        return None, seams, f"warning: the UVs could not be measured ({exc.message})"
    # as-is UVs are the ones the file's textures were painted on: no projection to advise
    return metrics, seams, None if options.method == AS_IS else _quality_warning(mesh, metrics, options)


def _quality_warning(mesh, metrics: dict, options: UnwrapOptions) -> str | None:
    """One clause naming what is extreme and a better method (box is measured: it is cheap)."""
    flipped, l2 = metrics["flipped_faces"] / max(metrics["faces"], 1), metrics["l2_stretch"]
    bad = ([f"L2 stretch {l2:.3g}"] if l2 > WARN_L2 else []) + (
        [f"{metrics['flipped_faces']} flipped faces ({flipped:.1%})"] if flipped > WARN_FLIPPED else [])
    if not bad:
        return None
    hint = "try --method xatlas"
    if options.method not in ("box", "xatlas"):
        from texprep.geometry.unwrap import project
        from texprep.metrics.distortion import measure

        try:
            lay = project(mesh, replace(options, method="box", repeat=None, axis="auto", center=None, caps=False,
                                        xatlas=None, uv_space="tiles", tangents=False))
            box = measure(mesh.positions[lay.vmapping], lay.indices, lay.uv, texel_aspect=options.texel_aspect)
            if box["l2_stretch"] <= WARN_L2 and box["flipped_faces"] <= WARN_FLIPPED * box["faces"]:
                hint = f"try --method box (L2 {box['l2_stretch']:.3g}, {box['flipped_faces']} flipped) or xatlas"
        except InputError:
            pass
    return f"warning: {' and '.join(bad)}: {hint}"
