"""`texprep demo`: the recipe pipelines/demo.toml on embedded procedural assets (nothing is
downloaded), run by ``run_batch`` like any recipe.

Each cell (sample model x UV method: load -> material.ingest -> uv.METHOD -> tangents ->
metrics -> export.glb) is unwrapped once; the table and the report (the recipe's
``report.write`` batch step) are made from the cells' own records and metrics files, so
``texprep demo -o D`` and ``texprep run pipelines/demo.toml -o D`` write the same bytes.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from texprep.geometry.unwrap import METHODS

DEMO_MODELS = ("bust", "capsule", "torus")
RECIPE = Path(__file__).resolve().parent / "pipelines" / "demo.toml"  # shipped in the package


def demo_plan(out_dir: str | Path, *, methods: tuple[str, ...] = METHODS, models: tuple[str, ...] = DEMO_MODELS,
              overwrite: bool = False, report: bool = True):
    """The RecipePlan of pipelines/demo.toml for ``models`` x ``methods`` into ``out_dir``."""
    from texprep.recipe import load_recipe

    sets = [f"inputs.sample={json.dumps(list(models))}", f"matrix.method={json.dumps(list(methods))}"]
    plan = load_recipe(RECIPE, sets, out_dir=out_dir)
    if not report:
        plan = replace(plan, after=tuple(s for s in plan.after if s.name != "report.write"))
    if overwrite:
        plan = replace(plan, ctx=replace(plan.ctx, overwrite=True))
    return plan


def run_demo(
    out_dir: str | Path = "texprep-demo",
    *,
    methods: tuple[str, ...] = METHODS,
    models: tuple[str, ...] = DEMO_MODELS,
    progress: Callable[[str], None] | None = None,
    overwrite: bool = False,
    report: bool = True,
    workers: int | None = None,
) -> dict[str, Any]:
    """Run the demo recipe; returns a JSON-ready summary (the run's, plus a row per cell).

    ``out_dir`` is a batch output folder (docs/safety.md, "The batch road"): a second demo into
    it resumes (finished cells are skipped). ``report``: also write report/ (its figures need
    matplotlib, the report extra).
    """
    from texprep.batch import run_batch
    from texprep.stages.report import have_matplotlib

    plan = demo_plan(out_dir, methods=methods, models=models, overwrite=overwrite, report=report)
    say = progress or (lambda _m: None)
    summary = run_batch(plan, workers=workers, progress=lambda done, total, rec: say(f"{rec.get('id')} ({done}/{total})"))
    out = Path(plan.out_dir)
    steps = summary.get("batch", {})
    pack_json = json.loads((out / "sample-pack" / "material.json").read_text("utf-8"))
    notes = [] if have_matplotlib() or not report else ["the report has no figures: pip install 'texprep[report]' for them"]
    return {
        "out_dir": str(out),
        "pack": {"name": pack_json.get("name"), "roles": sorted(pack_json.get("maps", {})),
                 "resolution": list(pack_json.get("resolution", [0, 0])), "manifest": steps["material.publish"]["manifest"]},
        "results": [_row(plan, cell, rec) for cell, rec in zip(plan.cells, summary["cells"], strict=True)],
        "report": steps.get("report.write", {}),
        "run": str(out / "run.json"),
        "exit_code": summary["exit_code"],
        "notes": notes,
    }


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
