"""`texprep bake` as a library call: model + pack -> a subdivided, displaced, textured .glb.

The stage list (one road, texprep.registry.run): ``load -> material.ingest | material.source ->
uv.METHOD -> subdivide -> displace -> tangents -> weld -> textures -> export.glb``. ``bake``
is the in-memory part (a mesh or Asset in, an Asset out); ``bake_file`` writes and summarises.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from texprep import registry
from texprep.context import RunContext
from texprep.errors import InputError
from texprep.geometry.unwrap import UnwrapOptions
from texprep.select import uv_stage
from texprep.stages.bake import bake_error_against, bake_reference
from texprep.types import Asset, Mesh

if TYPE_CHECKING:
    from texprep.web.options import WebOptions
from texprep.unwrap_job import export_stage, literal, model_stages, web_clause


def geometry_stages(subdivide: dict[str, Any] | None = None, displace: dict[str, Any] | None = None,
                    ) -> list[registry.Stage]:
    """``subdivide -> displace -> tangents -> weld`` with the given stage options (subdivide's
    normals off unless asked: displace computes its own from the welded positions)."""
    return [registry.make("subdivide", **{"normals": False, **(subdivide or {})}),
            registry.make("displace", **(displace or {})), registry.make("tangents"), registry.make("weld")]


def bake(
    mesh: Mesh | Asset,
    pack: str | Path | None = None,
    *,
    method: str = "atlas",
    level: int | str = "auto",
    scheme: str = "midpoint",
    max_faces: int | None = None,
    scale: float | None = None,
    midlevel: float | None = None,
    scale_with_repeat: bool = False,
    ctx: RunContext | None = None,
) -> Asset:
    """Unwrap (unless ``method`` is None), subdivide, displace, tangents, weld; returns an Asset.

    ``pack`` is a raw or ingested pack attached first (None keeps ``mesh``'s material).
    """
    asset = mesh if isinstance(mesh, Asset) else Asset(mesh=mesh)
    stages = [registry.make("material.ingest", pack=Path(pack))] if pack is not None else []
    if method is not None:
        stages.append(uv_stage(UnwrapOptions(method=method), tile_size_given=False))
    stages += geometry_stages({"level": level, "scheme": scheme, "max_faces": max_faces},
                              {"scale": scale, "midlevel": midlevel, "scale_with_repeat": scale_with_repeat})
    with tempfile.TemporaryDirectory(prefix="texprep-bake-") as tmp:
        run_ctx = ctx or RunContext(cache_dir=Path(tmp))
        return registry.run(stages, asset, run_ctx)


def bake_stages(model: str | Path, out: str | Path, *, pack: str | Path | None = None, method: str = "atlas",
                subdivide: dict[str, Any] | None = None, displace: dict[str, Any] | None = None,
                max_texture: int | None = 2048, texture_format: str | None = None,
                texture_quality: int = 90, quantize: bool = True, web: WebOptions | None = None,
                ao: dict[str, Any] | None = None) -> list[registry.Stage]:
    """The stage list of ``texprep bake`` (options checked now, before any I/O); ``ao``: bake.ao's
    options, the stage put after displace (on the displaced surface, before tangents); it ends
    in export.web instead of export.glb with ``web``."""
    stages = model_stages(model, UnwrapOptions(method=method), pack=pack, tile_size_given=False)
    stages += geometry_stages(subdivide, displace)
    if ao is not None:
        stages.insert(next(i for i, s in enumerate(stages) if s.name == "displace") + 1, registry.make("bake.ao", **ao))
    stages.append(registry.make("textures", max_size=max_texture, format=texture_format, quality=texture_quality))
    stages.append(export_stage(out, web, quantize=quantize))
    return stages


def user_cache() -> Path | None:
    """``$XDG_CACHE_HOME/texprep/bake`` (else ~/.cache/texprep/bake): ingested packs, keyed by the
    sha256 of their files, so a second bake of a pack skips the ingest; None if not writable."""
    import os

    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "texprep" / "bake"
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return base if os.access(base, os.W_OK) else None


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def _l2_stretch(asset: Asset) -> float | None:
    """L2 stretch of the asset's mesh (measure's figure, without the chart topology it does not need)."""
    from texprep.metrics.distortion import l2_stretch

    try:
        return l2_stretch(asset.mesh, texel_aspect=float(asset.meta.get("texel_aspect", 1.0)))
    except InputError:
        return None


def _unmeasured(stage: registry.Stage) -> registry.Stage:
    """``stage`` (displace) with its in-stage bake error off: the job's tap measures it, with the
    same functions the stage uses (stages.bake.bake_reference, bake_error_against)."""
    return replace(stage, options=replace(stage.options, measure=False))


def bake_file(
    model: str | Path,
    out: str | Path,
    *,
    pack: str | Path | None = None,
    method: str = "atlas",
    subdivide: dict[str, Any] | None = None,
    displace: dict[str, Any] | None = None,
    max_texture: int | None = 2048,
    texture_format: str | None = None,
    texture_quality: int = 90,
    quantize: bool = True,
    overwrite: bool = False,
    progress: Callable[[str], None] | None = None,
    ctx: RunContext | None = None,
    web: WebOptions | None = None,
    ao: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run ``bake_stages`` and write ``out``; return a summary (line, bake error, both L2 figures,
    quantization errors, counts). ``quantize``: KHR_mesh_quantization (docs/gltf.md). A raw pack
    is ingested into ``ctx.cache_dir``, else the user cache (``user_cache``). ``web``: ``out`` is
    the web-ready glb (export.web, docs/web.md), its figures in ``summary["web"]``."""
    from texprep.ownership import check_output_file

    model, out = Path(model), Path(out)
    if out.suffix.lower() != ".glb":
        raise InputError("output must be a .glb file", out)
    stages = bake_stages(model, out, pack=pack, method=method, subdivide=subdivide, displace=displace,
                         max_texture=max_texture, texture_format=texture_format, texture_quality=texture_quality,
                         quantize=quantize, web=web, ao=ao)
    check_output_file(out, stages[-1].name, inputs=[model, *([pack] if pack is not None else [])], overwrite=overwrite)
    base = ctx or RunContext()
    with tempfile.TemporaryDirectory(prefix="texprep-bake-") as tmp:
        cache = base.cache_dir or user_cache() or Path(tmp)
        run_ctx = replace(base, out_dir=out.parent, name_template=literal(out.name), cache_dir=cache,
                          overwrite=overwrite, label=base.label or model.name, progress=progress or base.progress)
        uv_at = next(i for i, s in enumerate(stages) if s.name.startswith("uv."))
        at = next(i for i, s in enumerate(stages) if s.name == "displace")
        weld = stages[at].options.weld
        # measured beside the stages (taps): the unwrap's L2 beside subdivision, the bake error's
        # reference (the undisplaced surface) beside displace, the error and the displaced L2
        # beside tangents, weld, textures and the glb's writing; tangents copy vertices and weld
        # merges only those equal as written (float32), so the displaced mesh measures as the
        # baked one up to that rounding (equal on the test data: tests/test_bake.py)
        taps = {
            uv_at: lambda a, _e: _l2_stretch(a),
            at - 1: lambda a, _e: bake_reference(a, weld),
            at: lambda a, e: (bake_error_against(e[at - 1].result(), a), _l2_stretch(a)),
        }
        tapped: dict[int, Any] = {}
        stages = [*stages[:at], _unmeasured(stages[at]), *stages[at + 1:]]  # the error is the tap's
        asset = registry.run(stages, None, run_ctx, taps=taps, tapped=tapped, tap_threads=2)
        l2_unwrap, (err, l2_displaced) = tapped[uv_at], tapped[at]
    sub, dinfo = asset.meta["subdivide"], asset.meta.get("displacement")
    notes = list(asset.meta.get("notes", ()))
    summary = {
        "model": str(model), "output": str(out), "method": asset.meta["method"],
        "material": asset.material.name if asset.material is not None else None,
        "level": sub["level"], "scheme": sub["scheme"], "faces_before": sub["faces_before"],
        "triangles": asset.mesh.n_faces, "vertices": asset.mesh.n_vertices,
        "welded_vertices": sub["welded_vertices"], "bytes": out.stat().st_size,
        "subdivide": sub, "displacement": dinfo, "bake_error": err,
        # the unwrap's L2 (midpoint subdivision keeps it); the displaced surface's adds the relief's area
        "l2_stretch": {"unwrap": l2_unwrap, "displaced": l2_displaced},
        "stages": [s.name for s in stages], "warnings": notes,
        "quantization": asset.meta.get("quantization"), "ao": asset.meta.get("ao"),
        "web": asset.meta.get("web"),  # export.web's figures (texprep.web.run.optimize's stats)
    }
    error_text = (f"bake error RMS {err['rms']:.3g} ({err['rms_fraction']:.1%} of the amplitude), "
                  f"max {err['max']:.3g} ({err['max_fraction']:.1%})") if err else "not displaced"
    mb = summary["bytes"] / 1e6
    summary["line"] = (f"{model.name} ({sub['faces_before']:,} tris) -> {out.name} ({mb:.1f} MB), "
                       f"{summary['method']}, level {sub['level']} {sub['scheme']}: {asset.mesh.n_faces:,} tris, "
                       f"{asset.mesh.n_vertices:,} vertices; {error_text}; L2 stretch {_fmt(l2_unwrap)} "
                       f"(unwrap), {_fmt(l2_displaced)} (displaced surface)"
                       + (f"; AO baked on TEXCOORD_1 (mean {summary['ao']['mean']:.2f})" if summary["ao"] else "")
                       + web_clause(summary["web"]) + "".join(f"\n{n}" for n in notes))
    return summary


DEMO_BAKE_MODEL = "bust"
DEMO_BAKE_FACES = 100_000  # keeps the demo's bake well under a second or two


def demo_bake(tmp: Path, out: Path, say: Callable[[str], None]) -> dict[str, Any]:
    """The demo's bake: the sample bust with the sample pack's displacement, glb/bust_baked.glb.

    ``tmp`` is the demo's staging folder (its ingested sample-pack/), ``out`` the folder named in
    the row; the stage list is ``bake_stages``' geometry on a sample model.
    """
    say(f"{DEMO_BAKE_MODEL}: bake")
    stages = [registry.make("load", sample=DEMO_BAKE_MODEL), registry.make("material.ingest", pack=tmp / "sample-pack"),
              registry.make("uv.cylindrical"), *geometry_stages({"max_faces": DEMO_BAKE_FACES}),
              registry.make("export.glb", name="glb/bust_baked.glb")]
    asset = registry.run(stages, None, RunContext(out_dir=tmp, cache_dir=tmp / ".bake-cache"))
    glb = Path(asset.meta["glb"])
    err = asset.meta.get("bake_error") or {}
    return {"model": DEMO_BAKE_MODEL, "glb": str(out / glb.relative_to(tmp)), "bytes": glb.stat().st_size,
            "level": asset.meta["subdivide"]["level"], "triangles": asset.mesh.n_faces,
            "bake_rms_fraction": err.get("rms_fraction"), "bake_max_fraction": err.get("max_fraction")}
