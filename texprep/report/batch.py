"""``texprep report`` as a batch: a cell per model x method (the stages of pipelines/report.toml),
then the batch-level step ``report.write`` (texprep/stages/report.py) that aggregates them.

``run_batch_report`` runs that batch with texprep.batch.run_batch in a work folder inside OUT's
staging folder and puts the report folder it wrote at OUT whole (the cells' glbs and metrics
files are dropped).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.geometry.unwrap import AS_IS, METHODS

FOLDER = "report"  # report.write's folder inside the work folder
WORK = "texprep-report-work"  # the batch's out_dir inside OUT's staging folder
FILES = {"json": "report.json", "md": "report.md", "html": "report.html", "timings": "timings.json"}


def report_recipe(model: Path, methods: Sequence[str], key: str, *, tile_size: float,
                  texel_aspect: float = 1.0) -> dict[str, Any]:
    """The recipe (a parsed TOML document) of one model's cells, one per method: pipelines/
    report.toml's stages ``load -> uv.METHOD -> metrics (weld = "position", overlap) ->
    export.glb``; ``key`` (the model's report id) names its files, so two models both named
    ``bunny`` write apart."""
    uv: dict[str, Any] = {"use": "uv.{method}"}
    if AS_IS not in methods:  # the file's own UVs take no options (one table serves every method)
        uv.update(tile_size=tile_size, texel_aspect=texel_aspect)
    return {"name": "report", "template": f"glb/{key}_{{method}}.glb",
            "inputs": {"model": [str(model)]}, "matrix": {"method": list(methods)},
            "stage": [{"use": "load"}, uv,
                      {"use": "metrics", "file": f"metrics/{key}_{{method}}.json", "weld": "position",
                       "overlap": True},
                      {"use": "export.glb", "name": f"glb/{key}_{{method}}.glb"}]}  # not the run's template: one per model


def report_plan(
    models: Sequence[Path], methods: Sequence[tuple[str, ...]], work: Path, *, tile_size: float,
    texel_aspect: float = 1.0, ctx: RunContext | None = None, step: dict[str, Any] | None = None,
) -> Any:
    """The batch of ``texprep report``: a cell per model x method (``methods[i]``: model i's
    columns, in order), then ``report.write`` with ``step`` (figures, renders, env, pack)."""
    from texprep import registry
    from texprep.recipe import plan_from_dict
    from texprep.report.run import _slug

    taken: set[str] = set()
    cells, plan = [], None
    for model, cols in zip(models, methods, strict=True):
        key = _slug(model.stem, taken)  # the report's row id: bunny, bunny-2, ...
        # as-is takes no tile options: it gets a table of its own
        groups = [tuple(m for m in cols if m != AS_IS), tuple(m for m in cols if m == AS_IS)]
        found = {}
        for group in filter(None, groups):
            doc = report_recipe(model, group, key, tile_size=tile_size, texel_aspect=texel_aspect)
            plan = plan_from_dict(doc, base=Path.cwd(), out_dir=work)
            for c in plan.cells:
                # the load stage reads the path as given: the row and its errors name it so
                stages = tuple(replace(s, options=replace(s.options, path=model)) if s.name == "load" else s
                               for s in c.stages)
                found[c.values["method"]] = replace(c, id=f"{key}__{c.id.rsplit('__', 1)[-1]}", stages=stages,
                                                    values={**c.values, "model": key})
        cells += [found[m] for m in cols]
    if plan is None:
        raise InputError("no models given")
    run_ctx = plan.ctx if ctx is None else replace(ctx, out_dir=plan.ctx.out_dir, name_template=plan.ctx.name_template,
                                                   cache_dir=plan.ctx.cache_dir)
    return replace(plan, cells=tuple(cells), ctx=run_ctx, after=(registry.make_batch("report.write", **(step or {})),))


def default_methods(models: Sequence[Path], wanted: tuple[str, ...] | None, say) -> list[tuple[str, ...]]:
    """Each model's columns: ``wanted``, else the four projections plus as-is where it has UVs."""
    from texprep.geometry.io import load_mesh

    out = []
    for model in models:
        say(0, 0, f"loading {model.name}")  # total 0: not known until every model is loaded
        if wanted is not None:
            out.append(wanted)
            continue
        try:
            has_uvs = load_mesh(model).uvs is not None
        except Exception:  # noqa: BLE001 - an unreadable model still gets its row (report.write)
            has_uvs = False
        out.append((*METHODS, AS_IS) if has_uvs else tuple(METHODS))
    return out


def run_batch_report(models: list[Path], out: Path, wanted: tuple[str, ...] | None, *, tile_size: float,
                     texel_aspect: float, pack: Path | None, figures: bool, renders: bool, env: Path | None,
                     progress, overwrite: bool, ctx: RunContext | None) -> dict[str, Any]:
    """Run the report batch in OUT's staging folder; put its report folder at ``out`` whole; the report.

    InputError (nothing written at ``out``) when no cell at all could be measured."""
    from texprep.atomic import atomic_dir
    from texprep.batch import run_batch
    from texprep.report.run import check_report_dir

    say = progress or (lambda _d, _t, _w: None)
    methods = default_methods(models, wanted, say)
    step = {"folder": FOLDER, "figures": figures, "renders": renders,
            "env": None if env is None else str(env), "sky": env is None,
            "pack": None if pack is None else str(pack), "methods": "default" if wanted is None else list(wanted)}
    # the batch runs inside OUT's staging folder: OUT's file system, its errors name OUT, and
    # the report folder is then renamed into place whole (texprep.atomic)
    with atomic_dir(out, verify=lambda: check_report_dir(out, overwrite=overwrite)) as stage:
        work = stage / WORK
        plan = report_plan(models, methods, work, tile_size=tile_size, texel_aspect=texel_aspect, ctx=ctx, step=step)
        total = len(plan.cells)

        def cell_done(done: int, _total: int, record: dict[str, Any]) -> None:
            v = record.get("values", {})
            say(done, total, f"{v.get('model')} / {v.get('method')}")

        say(0, total, "measuring")
        run_batch(plan, workers=1, resume=False, progress=cell_done)  # one process: xatlas isolated per cell
        built = work / FOLDER
        report = json.loads((built / FILES["json"]).read_text("utf-8"))
        if report["summary"]["ok"] == 0:
            first = next((c["error"] for r in report["models"] for c in r["cells"] if c["error"]), "no cells")
            raise InputError(f"nothing could be measured: every model x method failed (first: {first})")
        timings = json.loads((built / FILES["timings"]).read_text("utf-8"))
        for entry in built.iterdir():  # report.write's folder, ownership record included, is OUT's
            os.replace(entry, stage / entry.name)
        shutil.rmtree(work)  # the cells' glbs, metrics files and run.json: the report's drafts
    report["files"] = {k: str(out / v) for k, v in FILES.items()}
    report["timings"] = timings
    return report


_PACKS: dict[str, dict[str, Any]] = {}  # pack -> its entry, while one run_report uses it (read once)


def pack_info(pack: str | Path) -> dict[str, Any]:
    """The report's entry of a pack (raw or ingested): name, path, tile size, texel aspect, tiles."""
    if str(pack) in _PACKS:
        return _PACKS[str(pack)]
    from texprep.unwrap_job import resolve_pack

    with tempfile.TemporaryDirectory(prefix="texprep-report-") as tmp:
        material = resolve_pack(pack, Path(tmp))
    tile = material.tile_size_m
    width, height = material.resolution
    return {"name": material.name, "path": str(pack), "tile_size_m": None if tile is None else float(tile),
            "texel_aspect": width / height if width and height else 1.0,
            "tiles": "gltf_material" not in material.manifest}  # a texture pack tiles; a glb's own atlas does not


@contextlib.contextmanager
def remembered_pack(pack: str | Path | None, entry: dict[str, Any] | None) -> Iterator[None]:
    """While it lasts, report.write finds the pack entry run_report read (no second ingest)."""
    if pack is None:
        yield
        return
    _PACKS[str(pack)] = entry
    try:
        yield
    finally:
        _PACKS.pop(str(pack), None)
