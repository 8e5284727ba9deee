"""`texprep unwrap` as a library call: model file (+ pack) -> .glb, with a summary dict.

Both are stage lists run by the one runner (texprep.registry.run): ``unwrap`` is
``uv.METHOD -> tangents`` on a mesh, ``unwrap_file`` is ``load -> [material] -> uv.METHOD ->
tangents -> export.glb``, the same list a recipe cell with those stages runs (same bytes).
"""

from __future__ import annotations

import dataclasses
import importlib
import tempfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from texprep import registry
from texprep.context import RunContext
from texprep.errors import InputError
from texprep.geometry.unwrap import AS_IS, UnwrapOptions
from texprep.select import uv_stage  # noqa: F401  (also part of this module's API)
from texprep.types import Asset, MaterialPack, Mesh

if TYPE_CHECKING:
    from texprep.web.options import WebOptions


def unwrap(
    mesh: Mesh | Asset,
    method: str = "spherical",
    *,
    options: UnwrapOptions | None = None,
    tangents: bool = True,
    ctx: RunContext | None = None,
    **kw: Any,
) -> Asset:
    """Project, split at the seams and (by default) add MikkTSpace tangents; returns a new Asset.

    The stage list ``uv.METHOD`` (+ ``tangents``) through registry.run; ``ctx`` holds the run
    settings (xatlas isolation, timeout, label).
    """
    asset = mesh if isinstance(mesh, Asset) else Asset(mesh=mesh)
    opts = options or UnwrapOptions(method=method, **kw)
    stages = [uv_stage(opts), *([registry.make("tangents")] if tangents else [])]
    return registry.run(stages, asset, ctx)


def resolve_pack(pack: str | Path, workdir: Path) -> MaterialPack:
    """An ingested pack (has material.json) as is; a raw pack or .zip is ingested into workdir."""
    from texprep.ingest import ingest_pack, load_pack

    pack = Path(pack)
    if (pack / "material.json").is_file():
        return load_pack(pack)
    return ingest_pack(pack, workdir / "pack")


def unwrap_stages(
    model: str | Path,
    out: str | Path,
    options: UnwrapOptions,
    *,
    pack: str | Path | None = None,
    tile_size_given: bool = True,
    tangents: bool = True,
    web: WebOptions | None = None,
    ao: dict[str, Any] | None = None,
) -> list[registry.Stage]:
    """The stage list of ``texprep unwrap``: load, material, uv.METHOD, [bake.ao with ``ao``'s
    options], tangents, export.glb (export.web with ``web``)."""
    stages = model_stages(model, options, pack=pack, tile_size_given=tile_size_given)
    if ao is not None:
        stages.append(registry.make("bake.ao", **ao))
    if tangents:
        stages.append(registry.make("tangents"))
    stages.append(export_stage(out, web))
    return stages


def export_stage(out: str | Path, web: WebOptions | None = None, **glb: Any) -> registry.Stage:
    """The stage that writes ``out``: export.glb with ``glb``'s options, or export.web with ``web``'s."""
    name = literal(Path(out).name)
    if web is None:
        return registry.make("export.glb", name=name, **glb)
    return registry.make("export.web", name=name, **dataclasses.asdict(web))


def model_stages(model: str | Path, options: UnwrapOptions, *, pack: str | Path | None = None,
                 tile_size_given: bool = True) -> list[registry.Stage]:
    """load, the material (the pack's, or a glTF's own where its UVs allow), uv.METHOD: the head
    every job that unwraps a model file shares (unwrap, bake)."""
    model = Path(model)
    stages = [registry.make("load", path=model)]
    if pack is not None:
        stages.append(registry.make("material.ingest", pack=Path(pack)))
    elif model.suffix.lower() in (".gltf", ".glb"):
        stages.append(registry.make("material.source", own_uvs=options.method == AS_IS))
    stages.append(uv_stage(options, tile_size_given=tile_size_given))
    return stages


def literal(name: str) -> str:
    """A file name as a file-name template that formats to itself (braces doubled)."""
    return name.replace("{", "{{").replace("}", "}}")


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
    tangents: bool = True,
    progress: Callable[[str], None] | None = None,
    overwrite: bool = False,
    ctx: RunContext | None = None,
    measure: str = "full",
    web: WebOptions | None = None,
    ao: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run ``unwrap_stages`` (load, unwrap with ``options``, write ``out``); return a summary.

    ``measure``: "full" puts every metric in ``summary["metrics"]``; "line" measures only what
    the summary line prints (L2 stretch and flipped faces for its warning; metrics None).

    ``ctx`` holds the run settings (isolation, timeout); its output folder and template are set
    from ``out``. An existing ``out`` is replaced only if it is texprep's unedited output or
    ``overwrite`` is set, and never if it is ``model`` or ``pack`` (docs/safety.md). ``web``:
    ``out`` is the web-ready glb (export.web, docs/web.md); its figures in ``summary["web"]``.
    """
    from texprep.ownership import check_output_file

    if measure not in MEASURES:
        raise InputError(f"measure must be one of {', '.join(map(repr, MEASURES))}, got {measure!r}")
    model, out = Path(model), Path(out)
    if out.suffix.lower() != ".glb":
        raise InputError("output must be a .glb file", out)
    # before the work: never over an input, a user's file or an unwritable place (docs/safety.md)
    stages = unwrap_stages(model, out, options, pack=pack, tile_size_given=tile_size_given, tangents=tangents, web=web, ao=ao)
    check_output_file(out, stages[-1].name, inputs=[model, *([pack] if pack is not None else [])], overwrite=overwrite)
    base = ctx or RunContext()
    with tempfile.TemporaryDirectory(prefix="texprep-") as tmp:  # pack ingest and source maps
        run_ctx = replace(base, out_dir=out.parent, name_template=literal(out.name), cache_dir=Path(tmp),
                          overwrite=overwrite, label=base.label or model.name,
                          progress=progress or base.progress)
        asset, (metrics, warning) = _run_and_measure(stages, options, run_ctx, measure)
    material = asset.material
    notes = list(asset.meta.get("notes", ()))
    aspect = float(asset.meta.get("texel_aspect", 1.0))
    tile = options.tile_size
    if not tile_size_given:
        tile = float(material.tile_size_m) if material is not None and material.tile_size_m else 1.0
    stats = dict(asset.meta["uv_stats"])
    seams = int(asset.meta["seam_vertices"])  # counted once, by project() on the layout as written
    summary = {
        "model": str(model),
        "output": str(out),
        "method": asset.meta["method"],
        "requested_method": options.method,
        "triangles": asset.mesh.n_faces,
        "source_vertices": asset.meta["source_vertices"],
        "vertices": asset.mesh.n_vertices,
        "seam_vertices": seams,
        "charts": metrics["charts"] if metrics else None,
        "tile_size": tile,
        "texel_aspect": aspect,
        "bytes": out.stat().st_size,
        "uv_stats": stats,
        "material": material.name if material is not None else None,
        "metrics": metrics,
        "stages": [s.name for s in stages],
        "warnings": [w for w in (warning, *notes) if w],
        "web": asset.meta.get("web"),  # export.web's figures (texprep.web.run.optimize's stats)
        "ao": asset.meta.get("ao"),
    }
    method_text = asset.meta["method"]
    if options.method == "auto":
        method_text = f"auto -> {method_text} (lowest L2 stretch)"
    summary["line"] = (
        f"{model.name} ({_tris(asset.mesh.n_faces)}) -> {out.name} ({_size(summary['bytes'])}), "
        f"{method_text}, {summary['seam_vertices']} seam vertices"
        + (f"; {warning}" if warning else "")
        + (f"; AO baked on TEXCOORD_1 (mean {summary['ao']['mean']:.2f})" if summary["ao"] else "")
        + web_clause(summary["web"])
        + "".join(f"\n{n}" for n in notes)
    )
    return summary


def web_clause(web: dict[str, Any] | None) -> str:
    """The summary line's web part: what the web glb holds and how big its geometry is."""
    if not web:
        return ""
    g, gb = web["geometry"], web["geometry_bytes"]
    levels: dict[float, int] = {}
    for level in web["lod"]:  # one entry per mesh and ratio
        levels[level["ratio"]] = levels.get(level["ratio"], 0) + level["triangles"]
    lods = f", LODs {' / '.join(_tris(n) for n in levels.values())}" if levels else ""
    return (f"; web: {_tris(g['triangles'])}, geometry {_size(gb['compressed'])}, "
            f"{len(web['textures'])} textures re-encoded{lods} ({', '.join(web['extensions']) or 'no extensions'})")


def _run_and_measure(stages: list[registry.Stage], options: UnwrapOptions, ctx: RunContext, what: str = "full"):
    """Run ``stages``; the summary's measure is a tap on the uv stage (beside the stages after it).

    Tangents and export.glb move no corner's position or UV, and every metric and the box hint
    depend on corner values alone (position ids are by value), so the uv stage's mesh measures
    as the written one does (tests/test_unwrap_measure.py).
    """
    uv_at = max(i for i, s in enumerate(stages) if s.name.startswith("uv."))
    taps = {
        # scipy's import (~0.15 s, GIL-bound) beside the uv stage: beside the load it slowed the
        # OBJ reader's two threads (1.1M OBJ load 0.80-0.97 -> 0.56-0.75 s, docs/loading.md)
        0: lambda _asset, _earlier: importlib.import_module("scipy.sparse.csgraph"),
        uv_at: lambda asset, _earlier: _measure_written(asset, options, float(asset.meta.get("texel_aspect", 1.0)), what),
    }
    tapped: dict[int, Any] = {}
    asset = registry.run(stages, None, ctx, taps=taps, tapped=tapped)
    return asset, tapped[uv_at]


# the summary line warns above these (docs/unwrap.md, "Warnings")
WARN_L2 = 3.0  # L2 stretch: texels on average about 3x off the ideal scale somewhere
WARN_FLIPPED = 0.01  # fraction of faces whose UVs are mirrored against their chart


MEASURES = ("full", "line")  # unwrap_file's measure: every metric, or what the summary line prints


def _measure_written(asset: Asset, options: UnwrapOptions, aspect: float,
                     what: str = "full") -> tuple[dict | None, str | None]:
    """Metrics and a quality warning of the mesh exactly as the .glb stores it; ``what="line"``
    computes only the line's figures (L2 stretch, flipped faces: l2_and_flips, the same numbers)
    and returns None for the metrics."""
    from texprep.geometry.layout import as_written
    from texprep.metrics.distortion import l2_and_flips, measure

    out = asset.mesh
    pos, uv = as_written(out.positions, out.uvs)
    try:
        metrics = (measure if what == "full" else l2_and_flips)(pos, out.indices, uv, texel_aspect=aspect)
    except InputError as exc:  # e.g. every face lost its UV area: say so, the glb is written
        return None, f"warning: the UVs could not be measured ({exc.message})"
    # as-is UVs are the ones the file's textures were painted on: no projection to advise
    bare = Mesh(out.positions, out.indices, name=out.name)  # box maps faces on their own: seams do not matter
    warning = None if options.method == AS_IS else _quality_warning(bare, metrics, options, aspect)
    return (metrics if what == "full" else None), warning


HINT_FACES = 100_000  # box's hint is measured on at most this many faces (every k-th one)


def _face_sample(mesh: Mesh) -> tuple[Mesh, int]:
    """Every k-th face: box maps each face on its own, so a sample estimates its distortion."""
    from texprep.metrics.charts import used_vertices

    stride = -(-mesh.n_faces // HINT_FACES)
    if stride <= 1:
        return mesh, 1
    faces = mesh.indices[::stride]
    used = used_vertices(faces, mesh.n_vertices)  # np.unique's result without its sort
    remap = np.empty(mesh.n_vertices, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return Mesh(mesh.positions[used], remap[faces], name=mesh.name), stride


def _box_corners(mesh: Mesh, options: UnwrapOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, indices, uv) of project(mesh, options) for box, with every corner's values
    those of the mesh welded first, without project's weld and seam count (tested).

    Box maps each face on its own from its corners' positions, so welding moves no corner's
    value (bit-equal positions; -0.0 and 0.0 change no measured figure).
    """
    from texprep.geometry import projection
    from texprep.geometry.validate import check_unwrappable

    check_unwrappable(mesh)
    lay = projection.box(mesh, tile_size=options.tile_size)
    uv = lay.uv
    if options.texel_aspect != 1.0 and options.uv_space == "tiles":  # project's square texels
        uv = uv * np.array([1.0, options.texel_aspect])
    return mesh.positions[lay.vmapping], lay.indices, uv


def _quality_warning(mesh: Mesh, metrics: dict, options: UnwrapOptions, aspect: float) -> str | None:
    """One clause naming what is extreme and a better method (box is measured: it is cheap)."""
    flipped, l2 = metrics["flipped_faces"] / max(metrics["faces"], 1), metrics["l2_stretch"]
    bad = ([f"L2 stretch {l2:.3g}"] if l2 > WARN_L2 else []) + (
        [f"{metrics['flipped_faces']} flipped faces ({flipped:.1%})"] if flipped > WARN_FLIPPED else [])
    if not bad:
        return None
    hint = "try --method xatlas"
    if options.method not in ("box", "xatlas"):
        from texprep.metrics.distortion import l2_and_flips

        try:
            sample, stride = _face_sample(mesh)
            corners = _box_corners(sample, replace(options.for_method("box"), texel_aspect=aspect))
            box = l2_and_flips(*corners, texel_aspect=aspect)
            if box["l2_stretch"] <= WARN_L2 and box["flipped_faces"] <= WARN_FLIPPED * box["faces"]:
                flipped = f"{box['flipped_faces']} flipped" + (f", from 1 face in {stride}" if stride > 1 else "")
                hint = f"try --method box (L2 {box['l2_stretch']:.3g}, {flipped}) or xatlas"
        except InputError:
            pass
    return f"warning: {' and '.join(bad)}: {hint}"
