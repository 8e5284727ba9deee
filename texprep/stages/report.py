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
    extra, is installed); ``renders``: a pbr and a checker picture per cell (GL), of
    ``render_size`` pixels, lit by ``env`` (a map; None: the generated sky with ``sky``, else the
    first map of $TEXPREP_DATA/envmaps, as the demo). ``pack``: the pack whose name, tile size
    and tiling the report records when the cells attach none (texprep report --pack).
    ``methods``: the methods the report records as asked for ("default": none were, as texprep
    report without --methods; None: the cells' own)."""

    folder: str = "report"
    figures: bool | None = None
    renders: bool = False
    render_size: int = 384
    env: Path | None = None
    sky: bool = False
    pack: Path | None = None
    methods: tuple[str, ...] | str | None = None

    def __post_init__(self) -> None:
        _folder(self.folder, "folder")
        if isinstance(self.methods, list):
            object.__setattr__(self, "methods", tuple(self.methods))
        if not (self.methods in (None, "default") or isinstance(self.methods, tuple)
                and all(isinstance(m, str) for m in self.methods)):
            raise InputError(f"methods must be a list of method names or \"default\", got {self.methods!r}")
        if isinstance(self.render_size, bool) or not (isinstance(self.render_size, int) and 16 <= self.render_size <= 4096):
            raise InputError(f"render_size must be a whole number of pixels in 16..4096, got {self.render_size!r}")
        for name in ("env", "pack"):
            if isinstance(getattr(self, name), str):
                object.__setattr__(self, name, Path(getattr(self, name)))


def _stage(cell, name: str):
    return next((s for s in cell.stages if s.name == name), None)


def have_matplotlib() -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec("matplotlib") is not None
    except ValueError:  # sys.modules["matplotlib"] is None: imports of it are blocked
        return False


def _pack(plan, ctx: RunContext, options: ReportOptions | None = None) -> tuple[dict[str, Any] | None, Any]:
    """The report's pack entry (name, tile size, texel aspect): ``options.pack``'s, else the
    one the cells' material.ingest attached; and that MaterialPack (the renders wear it)."""
    from texprep.stages.material import resolve

    if options is not None and options.pack is not None:
        from texprep.report.batch import pack_info

        return pack_info(options.pack), None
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

    by_id = {r.get("id"): r for r in records}
    figures = have_matplotlib() if options.figures is None else options.figures
    # renders asked for go in; with figures left to the extra, they go with the figures
    renders = options.renders and (figures or options.figures is not None)
    rows: dict[str, tuple[str, str | None, list]] = {}  # the cells' model value -> (name, path, cells)
    info: dict[str, dict[str, Any]] = {}
    for cell in plan.cells:
        metrics_stage, glb_stage, load_stage = _stage(cell, "metrics"), _stage(cell, "export.glb"), _stage(cell, "load")
        if metrics_stage is None or metrics_stage.options.file is None:
            raise InputError("report.write: every cell needs a metrics stage with a file to report on")
        cctx = ctx.with_values(**cell.values)
        path = None if load_stage is None or load_stage.options.path is None else str(load_stage.options.path)
        key = str(cell.values.get("model", path or cell.id))
        method = str(cell.values.get("method", cell.id))
        cells = rows.setdefault(key, (Path(path).stem if path is not None else key, path, []))[2]
        rec = by_id.get(cell.id) or {}
        seconds = float((rec.get("timings") or {}).get("total_s") or 0.0)
        if rec.get("status") not in ("ok", "skipped"):
            error = str(rec.get("error") or rec.get("status"))  # without the file: the row names the model
            cells.append(CellResult(method, error=error.removeprefix(f"{rec.get('error_file')}: "),
                                    error_type=rec.get("error_type"), seconds=seconds))
            continue
        doc = json.loads(cctx.output_path(metrics_stage.options.file).read_text("utf-8"))
        info.setdefault(key, {"faces": doc.get("faces"), "vertices": doc.get("vertices"), "has_uvs": False})
        measured = None
        if (figures or renders) and glb_stage is not None:
            measured = _measured(method, doc, cctx.output_path(glb_stage.options.name))
        cells.append(CellResult(method, metrics=doc["metrics"], measured=measured, seconds=seconds))
    for key, (_name, path, cells) in rows.items():
        if path is None:
            continue
        found = _model_info(Path(path))  # the loaded model's own counts (texprep report's row)
        if "error" in found:  # its cells failed on it too: the row says why once, each cell the same
            cells[:] = [CellResult(c.method, error=f"model could not be loaded: {found['error']}",
                                   seconds=c.seconds) for c in cells]
        info[key] = found
    pack, _material = _pack(plan, ctx, options)
    tile = next((s.options.tile_size for c in plan.cells for s in c.stages
                 if s.name.startswith("uv.") and getattr(s.options, "tile_size", None) is not None), None)
    tile = tile or (pack or {}).get("tile_size_m") or 1.0
    aspect = next((s.options.texel_aspect for c in plan.cells for s in c.stages
                   if s.name.startswith("uv.") and getattr(s.options, "texel_aspect", None) is not None), None)
    methods = (None if options.methods == "default" else list(options.methods) if options.methods else
               list(dict.fromkeys(str(c.values.get("method")) for c in plan.cells if "method" in c.values)))
    run = report_from_cells([(name, path, info.get(key, {}), cells) for key, (name, path, cells) in rows.items()],
                            methods, tile_size=tile, pack=pack,
                            texel_aspect=aspect or (pack or {}).get("texel_aspect") or 1.0)
    env = None
    if renders:
        from texprep.render.env import load_environment
        from texprep.render.sheet import demo_environment

        env = load_environment(options.env) if options.env is not None else None if options.sky else demo_environment()
    target = Path(plan.out_dir) / options.folder
    paths = write_report(run, target, figures=figures, overwrite=ctx.overwrite, renders=renders, env=env,
                         render_size=options.render_size)
    return {k: str(v) for k, v in paths.items()}


def _measured(method: str, doc: dict[str, Any], glb: Path):
    """The UV geometry a figure draws, read back from the cell's glb."""
    from texprep.gltf.read import read_glb
    from texprep.select import Measured

    mesh = read_glb(glb)
    return Measured(method, doc["metrics"], mesh.positions, mesh.indices, mesh.uvs)


def _model_info(path: Path) -> dict[str, Any]:
    """faces, vertices and has_uvs of the model file as loaded, or ``error``: why it cannot be."""
    from texprep.geometry.io import load_mesh
    from texprep.select import error_text

    try:
        mesh = load_mesh(path)
    except Exception as exc:  # noqa: BLE001 - the row says why; its cells failed on it too
        return {"faces": None, "vertices": None, "has_uvs": False, "error": error_text(exc)}
    return {"faces": mesh.n_faces, "vertices": mesh.n_vertices, "has_uvs": mesh.uvs is not None}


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
