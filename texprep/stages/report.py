"""Batch-level steps of a report: ``report.write`` (the distortion report of every cell) and
``material.publish`` (the run's ingested pack as a folder of its own). Each runs once, after
every cell, from the cells' own records and files: nothing is unwrapped or measured again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.registry import register_batch


def _folder(name: str, what: str) -> None:
    if not name or Path(name).is_absolute() or ".." in Path(name).parts or "{" in name:
        raise InputError(f"{what} must be a folder name inside the output folder, got {name!r}")


@dataclass(frozen=True)
class ReportOptions:
    """``folder`` inside the output folder; ``figures`` (None: when matplotlib, the report
    extra, is installed); ``renders``: a pbr and a checker picture per cell (GL), with the figures."""

    folder: str = "report"
    figures: bool | None = None
    renders: bool = False
    render_size: int = 384

    def __post_init__(self) -> None:
        _folder(self.folder, "folder")
        if not (isinstance(self.render_size, int) and 16 <= self.render_size <= 4096):
            raise InputError(f"render_size must be a whole number of pixels in 16..4096, got {self.render_size!r}")


def _stage(cell, name: str):
    return next((s for s in cell.stages if s.name == name), None)


def have_matplotlib() -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec("matplotlib") is not None
    except ValueError:  # sys.modules["matplotlib"] is None: imports of it are blocked
        return False


def _pack(plan, ctx: RunContext) -> tuple[dict[str, Any] | None, Any]:
    """The report's pack entry (name, tile size, texel aspect) of the cells' material.ingest."""
    from texprep.stages.material import resolve

    stage = next((s for c in plan.cells for s in c.stages if s.name == "material.ingest"), None)
    if stage is None:
        return None, None
    pack = resolve(stage.options, ctx)  # already in the run's cache: the cells ingested it
    w, h = pack.resolution
    return ({"name": pack.name, "path": None if stage.options.pack is None else str(stage.options.pack),
             "tile_size_m": None if pack.tile_size_m is None else float(pack.tile_size_m),
             "texel_aspect": w / h if w and h else 1.0}, pack)


def _report_outputs(plan, options: ReportOptions) -> tuple[Path, ...]:
    return (Path(plan.out_dir) / options.folder,)


@register_batch("report.write", ReportOptions, outputs=_report_outputs, command="report")
def report_write(plan, records, ctx: RunContext, options: ReportOptions) -> dict[str, str]:
    """The distortion report (report.json/md/html, figures) of every cell's metrics file."""
    from texprep.report.run import CellResult, report_from_cells, write_report
    from texprep.select import Measured

    by_id = {r.get("id"): r for r in records}
    figures = have_matplotlib() if options.figures is None else options.figures
    renders = options.renders and figures  # the renders sit beside the figures in the report
    models: dict[str, list] = {}
    info: dict[str, dict[str, Any]] = {}
    for cell in plan.cells:
        metrics_stage, glb_stage = _stage(cell, "metrics"), _stage(cell, "export.glb")
        if metrics_stage is None or metrics_stage.options.file is None:
            raise InputError("report.write: every cell needs a metrics stage with a file to report on")
        cctx = ctx.with_values(**cell.values)
        model, method = str(cell.values.get("model", cell.id)), str(cell.values.get("method", cell.id))
        rec = by_id.get(cell.id) or {}
        if rec.get("status") not in ("ok", "skipped"):
            models.setdefault(model, []).append(CellResult(method, error=rec.get("error") or rec.get("status")))
            continue
        doc = json.loads(cctx.output_path(metrics_stage.options.file).read_text("utf-8"))
        info.setdefault(model, {"faces": doc.get("faces"), "vertices": doc.get("vertices"), "has_uvs": False})
        measured = None
        if (figures or renders) and glb_stage is not None:
            from texprep.gltf.read import read_glb

            mesh = read_glb(cctx.output_path(glb_stage.options.name))
            measured = Measured(method, doc["metrics"], mesh.positions, mesh.indices, mesh.uvs)
        models.setdefault(model, []).append(CellResult(method, metrics=doc["metrics"], measured=measured))
    pack, material = _pack(plan, ctx)
    tile = next((s.options.tile_size for c in plan.cells for s in c.stages
                 if s.name.startswith("uv.") and getattr(s.options, "tile_size", None) is not None), None)
    tile = tile or (pack or {}).get("tile_size_m") or 1.0
    methods = list(dict.fromkeys(str(c.values.get("method")) for c in plan.cells if "method" in c.values))
    run = report_from_cells([(m, None, info.get(m, {}), cells) for m, cells in models.items()], methods,
                            tile_size=tile, pack=pack, texel_aspect=(pack or {}).get("texel_aspect") or 1.0)
    env = None
    if renders:
        from texprep.render.sheet import demo_environment

        env = demo_environment()
    target = Path(plan.out_dir) / options.folder
    paths = write_report(run, target, figures=figures, overwrite=ctx.overwrite, renders=renders, env=env,
                         render_size=options.render_size)
    return {k: str(v) for k, v in paths.items()}


@dataclass(frozen=True)
class PublishOptions:
    """``folder``: where the cells' ingested pack is copied, as an ingest output of its own."""

    folder: str = "sample-pack"

    def __post_init__(self) -> None:
        _folder(self.folder, "folder")


def _publish_outputs(plan, options: PublishOptions) -> tuple[Path, ...]:
    return (Path(plan.out_dir) / options.folder,)


@register_batch("material.publish", PublishOptions, outputs=_publish_outputs, command="ingest")
def material_publish(plan, records, ctx: RunContext, options: PublishOptions) -> dict[str, str]:
    """Copy the ingested pack the cells used out of the run's cache (material.json and maps)."""
    import shutil

    from texprep.atomic import atomic_dir
    from texprep.ingest import MANIFEST_NAME
    from texprep.ownership import check_output_dir, write_record

    _, pack = _pack(plan, ctx)
    if pack is None:
        raise InputError("material.publish: no cell has a material.ingest stage")
    src = Path(pack.root) if getattr(pack, "root", None) else None
    if src is None or not (src / MANIFEST_NAME).is_file():
        raise InputError("material.publish: the ingested pack has no folder to copy")
    target = Path(plan.out_dir) / options.folder
    check_output_dir(target, "ingest", overwrite=ctx.overwrite)
    with atomic_dir(target, verify=lambda: check_output_dir(target, "ingest", overwrite=ctx.overwrite)) as tmp:
        for entry in sorted(src.iterdir()):
            if entry.is_file() and not entry.is_symlink() and not entry.name.startswith(".texprep-"):
                shutil.copy2(entry, tmp / entry.name)
        write_record(tmp, "ingest")
    return {"manifest": str(target / MANIFEST_NAME)}
