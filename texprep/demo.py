"""`texprep demo`: the recipes pipelines/demo*.toml on embedded procedural assets (nothing is
downloaded), each run by ``run_batch`` like any recipe, then an index page of their pictures.

1. ``demo.toml`` into D: sample model x UV method cells (load -> material.ingest -> uv.METHOD ->
   tangents -> metrics -> export.glb -> render), unwrapped once; contact sheets (render.sheets),
   the report (report.write) and the ingested pack (material.publish) from the cells' records.
2. ``demo-bake.toml`` into D/bake: the bust displaced by the sample pack's height, drawn, and
   written again web-ready (export.web).
3. ``demo-transfer.toml`` into D/transfer: D/glb/bust_atlas.glb moved onto box UVs, drawn.
4. ``demo-web.toml`` into D/web: the web-ready glb decoded and drawn.

Each step is ``texprep run pipelines/NAME.toml -o FOLDER`` (steps 3 and 4 with ``--set`` naming
their input in D), byte for byte. D/index.html (texprep.demo_index) links every picture.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from texprep.geometry.unwrap import METHODS

DEMO_MODELS = ("bust", "capsule", "torus")
PIPELINES = Path(__file__).resolve().parent / "pipelines"  # shipped in the package
RECIPE = PIPELINES / "demo.toml"


@dataclass(frozen=True)
class Step:
    """A recipe the demo runs after demo.toml: its folder in D and the file in D it reads (or None)."""

    recipe: str
    folder: str
    source: str | None = None

    def path(self) -> Path:
        return PIPELINES / self.recipe


# in order: each one's source was written by a step before it
STEPS = (Step("demo-bake.toml", "bake"), Step("demo-transfer.toml", "transfer", "glb/bust_atlas.glb"),
         Step("demo-web.toml", "web", "bake/bust_displaced_web.glb"))


def _with(plan, overwrite: bool, cache_dir: Path | None = None):
    ctx = plan.ctx
    if overwrite:
        ctx = replace(ctx, overwrite=True)
    if cache_dir is not None:  # one cache for the demo's recipes: the sample pack is ingested once
        ctx = replace(ctx, cache_dir=cache_dir)
    return replace(plan, ctx=ctx)


def demo_plan(out_dir: str | Path, *, methods: tuple[str, ...] = METHODS, models: tuple[str, ...] = DEMO_MODELS,
              overwrite: bool = False, report: bool = True):
    """The RecipePlan of pipelines/demo.toml for ``models`` x ``methods`` into ``out_dir``."""
    from texprep.recipe import load_recipe

    sets = [f"inputs.sample={json.dumps(list(models))}", f"matrix.method={json.dumps(list(methods))}"]
    plan = load_recipe(RECIPE, sets, out_dir=out_dir)
    if not report:
        plan = replace(plan, after=tuple(s for s in plan.after if s.name != "report.write"))
    return _with(plan, overwrite)


def step_plan(step: Step, out_dir: str | Path, *, overwrite: bool = False, web: bool = True):
    """The RecipePlan of one of the demo's later recipes into ``out_dir``/``step.folder``;
    without ``web`` its export.web stages are left out (no web extra installed)."""
    from texprep.recipe import load_recipe

    out = Path(out_dir)
    sets = [] if step.source is None else [f"inputs.model={json.dumps(str((out / step.source).resolve()))}"]
    plan = load_recipe(step.path(), sets, out_dir=out / step.folder)
    if not web:
        plan = replace(plan, cells=tuple(_without_web(plan, c) for c in plan.cells))
    return _with(plan, overwrite, cache_dir=out / ".texprep-cache")


def _without_web(plan, cell):
    stages = tuple(s for s in cell.stages if s.name != "export.web")
    ctx = plan.ctx.with_values(**cell.values)
    return replace(cell, stages=stages, outputs=tuple(p for s in stages for p in s.outputs(ctx)))


def have_web() -> bool:
    """The web extra (meshoptimizer) is installed: the demo's web-ready glb can be written."""
    import importlib.util

    return importlib.util.find_spec("meshoptimizer") is not None


def run_demo(
    out_dir: str | Path = "texprep-demo",
    *,
    methods: tuple[str, ...] = METHODS,
    models: tuple[str, ...] = DEMO_MODELS,
    progress: Callable[[str], None] | None = None,
    overwrite: bool = False,
    report: bool = True,
    extras: bool = True,
    workers: int | None = None,
) -> dict[str, Any]:
    """Run the demo's recipes; returns a JSON-ready summary (a row per cell, each step's pictures).

    ``out_dir`` is a batch output folder (docs/safety.md, "The batch road"): a second demo into
    it resumes (finished cells are skipped). ``report``: also write report/ (its figures need
    matplotlib, the report extra). ``extras``: also the bake, transfer and web recipes (a step
    whose source the matrix did not make is left out).
    """
    from texprep.batch import run_batch
    from texprep.demo_index import write_index
    from texprep.errors import InputError
    from texprep.stages.report import have_matplotlib

    plan = demo_plan(out_dir, methods=methods, models=models, overwrite=overwrite, report=report)
    say = progress or (lambda _m: None)
    summary = run_batch(plan, workers=workers, progress=lambda done, total, rec: say(f"{rec.get('id')} ({done}/{total})"))
    out = Path(plan.out_dir)
    steps = summary.get("batch", {})
    pack_json = json.loads((out / "sample-pack" / "material.json").read_text("utf-8"))
    notes = [] if have_matplotlib() or not report else ["the report has no figures: pip install 'texprep[report]' for them"]
    web = have_web()
    if extras and not web:
        notes.append("the web-ready glb and its pictures are left out: pip install 'texprep[web]' for them")
    exit_code = summary["exit_code"]
    done: list[dict[str, Any]] = []
    for step in STEPS if extras else ():
        if step.source is not None and not (out / step.source).is_file():
            continue  # e.g. no bust x atlas cell in this matrix, or no web glb: nothing to read
        sub = step_plan(step, out, overwrite=overwrite, web=web)
        say(f"{sub.name} ({step.folder}/)")
        # one cell: a plain loop here (workers=1) spares a process pool's start
        res = run_batch(sub, workers=1)
        exit_code = max(exit_code, res["exit_code"])
        done.append(_step_row(step, sub, res))
    sheets = steps.get("render.sheets", {})
    try:
        index = str(write_index(out, sheets=sheets, steps=done, report=steps.get("report.write", {}), overwrite=overwrite))
    except InputError as exc:  # a user's index.html is kept; the rest of the demo stands
        index = None
        notes.append(f"index page not written: {exc}")
        exit_code = max(exit_code, 4)
    return {
        "out_dir": str(out),
        "pack": {"name": pack_json.get("name"), "roles": sorted(pack_json.get("maps", {})),
                 "resolution": list(pack_json.get("resolution", [0, 0])), "manifest": steps["material.publish"]["manifest"]},
        "results": [_row(plan, cell, rec) for cell, rec in zip(plan.cells, summary["cells"], strict=True)],
        "sheets": sheets,
        "report": steps.get("report.write", {}),
        "steps": done,
        "index": index,
        "run": str(out / "run.json"),
        "exit_code": exit_code,
        "notes": notes,
    }


def _step_row(step: Step, plan, summary: dict[str, Any]) -> dict[str, Any]:
    """What one later recipe wrote: its glbs and pictures (from its cells' records), or its error."""
    row: dict[str, Any] = {"recipe": step.recipe, "name": plan.name, "folder": str(plan.out_dir),
                           "run": str(Path(plan.out_dir) / "run.json"), "glbs": [], "pictures": []}
    for rec in summary["cells"]:
        if rec["status"] not in ("ok", "skipped"):
            row["error"] = f"{rec.get('id')}: {rec.get('error')}"
            continue
        for o in rec.get("outputs", ()):
            p = str(Path(plan.out_dir) / o["path"])
            row["glbs" if p.endswith(".glb") else "pictures"].append(p)
    return row


def _row(plan, cell, rec: dict[str, Any]) -> dict[str, Any]:
    """A table row from a cell's record and the metrics file it wrote."""
    row: dict[str, Any] = {"model": cell.values["model"], "method": cell.values["method"]}
    if rec["status"] not in ("ok", "skipped"):
        row["error"] = rec.get("error")
        return row
    ctx = plan.ctx.with_values(**cell.values)
    metrics_file = next(s for s in cell.stages if s.name == "metrics").options.file
    doc = json.loads(ctx.output_path(metrics_file).read_text("utf-8"))
    m = doc["metrics"]
    glb = next(Path(plan.out_dir) / o["path"] for o in rec["outputs"] if o["path"].endswith(".glb"))
    row.update(
        triangles=doc["faces"], glb=str(glb), bytes=glb.stat().st_size, seam_vertices=doc["seam_vertices"],
        l2_stretch=m["l2_stretch"], linf_stretch=m["linf_stretch"], angle_mean=m["angle"]["mean"],
        area_mean_abs_log=m["area"]["mean_abs_log"], flipped=m["flipped_faces"], charts=m["charts"],
    )
    return row
