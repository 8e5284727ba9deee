"""One transfer, model file -> .glb: read, new UVs, rasterise every map, (AO), gutters, merge,
write, measure. What the ``bake.transfer`` stage runs (texprep.stages.transfer)."""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import Any

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.transfer.options import TransferOptions


def choose_size(src, options: TransferOptions) -> tuple[int, float]:
    """(atlas side, the density it was sized from: the option's or the source's median)."""
    from texprep.transfer.layout import EXPECTED_FILL, MIN_SIZE, atlas_size, face_areas

    if options.size is not None:
        return options.size, 0.0
    if options.texel_density is not None:
        area = float(face_areas(src.mesh.positions, src.mesh.indices).sum())
        side = math.sqrt(area * options.texel_density ** 2 / EXPECTED_FILL)
        return int(min(max(2 ** math.ceil(math.log2(max(side, 1.0)) - 0.05), MIN_SIZE), options.max_size)), options.texel_density
    return atlas_size(src, options.max_size)


def transfer_file(model: str | Path, out: str | Path, options: TransferOptions, ctx: RunContext | None = None,
                  overwrite: bool = False) -> dict[str, Any]:
    """Transfer ``model``'s look onto new UVs and write ``out``; returns the summary."""
    from texprep.ownership import check_output_file
    from texprep.transfer import gutter, layout, merge, raster, source, write

    model, out = Path(model), Path(out)
    if out.suffix.lower() != ".glb":
        raise InputError("output must be a .glb file", out)
    check_output_file(out, write.COMMAND, inputs=[model], overwrite=overwrite)  # before the work
    ctx = ctx or RunContext()
    clock: dict[str, float] = {}
    t0 = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal t0
        now = time.perf_counter()
        clock[name] = round(now - t0, 3)
        t0 = now

    src = source.read_source(model)
    lap("read")
    size, density = choose_size(src, options)
    lay = layout.new_layout(src, options.method, size, options.padding, ctx)
    baked = layout.build(src, lay, size)
    lap("unwrap")
    maps = raster.rasterise(src, baked)
    lap("raster")
    ao = ao_stats = None
    mesh = baked.mesh
    if options.bake_ao:
        from texprep.transfer import ao as ao_mod

        ao, ao_stats = ao_mod.bake(mesh, mesh.uvs, size, options.ao_rays, options.ao_distance, maps.covered)
        lap("ao")
    nearest = gutter.nearest_covered(maps.covered)
    filled = raster.Maps(*(gutter.fill(getattr(maps, f), maps.covered, nearest) for f in raster.FIELDS),
                         covered=maps.covered)
    if ao is not None:
        ao = gutter.fill(ao[..., None], maps.covered, nearest)[..., 0]
    lap("gutter")
    gs = merge.groups(src)
    images = merge.encode(src, filled, ao)
    with tempfile.TemporaryDirectory(prefix="texprep-transfer-") as work:
        packs = merge.packs(src, gs, images, Path(work))
        glb = write.gather_groups(mesh, [(g.faces, p) for g, p in zip(gs, packs, strict=True)])
        write.write(glb, out)
    lap("write")
    summary: dict[str, Any] = {
        "model": str(model), "output": str(out), "method": options.method, "size": size,
        "padding": options.padding, "source_density": density or None,
        "triangles": mesh.n_faces, "vertices": mesh.n_vertices,
        "source_materials": len(src.materials), "materials": len(gs),
        "draw_calls": {"before": len(src.parts), "after": len(gs)},
        "coverage": float(maps.covered.mean()), "bytes": out.stat().st_size,
        "warnings": [w for w in (merge.describe(src, gs), *baked.notes) if w],
    }
    if ao_stats is not None:
        summary["ao"] = ao_stats
    if options.measure:
        from texprep.transfer import measure

        summary["error"] = measure.compare(model, out, baked, src, maps.covered, size=options.measure_size,
                                           cache_dir=ctx.cache_dir / "ibl" if ctx.cache_dir else None)  # None: the user's IBL cache
        lap("measure")
    summary["seconds"] = clock
    summary["line"] = _line(summary)
    return summary


def _line(s: dict[str, Any]) -> str:
    text = (f"{Path(s['model']).name} ({s['triangles']} tris, {s['source_materials']} materials) -> "
            f"{Path(s['output']).name}: {s['method']} UVs, atlas {s['size']}², {s['materials']} material(s), "
            f"{s['coverage']:.0%} of texels in charts")
    err = s.get("error")
    if err:
        text += (f"; pbr SSIM min {err['pbr']['ssim_min']:.3f}, normals SSIM min {err['normals']['ssim_min']:.3f}, "
                 f"density p95/p5 {err['density']['before']['spread']:.2f} -> {err['density']['after']['spread']:.2f}")
    return text + "".join(f"\n{w}" for w in s["warnings"])
