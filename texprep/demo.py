"""`texprep demo`: the main job on embedded procedural assets (nothing is downloaded).

Writes a sample pack and ingests it, then runs the demo recipe's cells (sample model x UV
method: load -> material.ingest -> uv.METHOD -> tangents -> metrics -> export.glb) through the
one runner, and writes the distortion report (report.html with its figures) of the same models
and methods, so every part of the tool runs end to end and shows what it did.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from texprep.geometry.unwrap import METHODS

DEMO_MODELS = ("bust", "capsule", "torus")
DEMO_TILE_M = 0.25  # one texture tile per 25 cm: the sample models are about 1 m tall
WRITERS = ("metrics", "export.glb")  # a failure here (a full disk) stops the demo: whole or nothing


def demo_recipe(pack: Path, methods: tuple[str, ...] = METHODS, models: tuple[str, ...] = DEMO_MODELS) -> dict[str, Any]:
    """The demo as a recipe document (pipelines/demo.toml, with the pack already ingested)."""
    return {
        "name": "demo",
        "template": "glb/{model}_{method}.glb",
        "inputs": {"sample": list(models)},
        "matrix": {"method": list(methods)},
        "stage": [
            {"use": "load"},
            {"use": "material.ingest", "pack": str(pack)},
            {"use": "uv.{method}"},  # tile_size: the pack's tile_size_m
            {"use": "tangents"},
            {"use": "metrics", "file": "metrics/{model}_{method}.json"},
            {"use": "export.glb"},
        ],
    }


def run_demo(
    out_dir: str | Path = "texprep-demo",
    *,
    methods: tuple[str, ...] = METHODS,
    models: tuple[str, ...] = DEMO_MODELS,
    progress: Callable[[str], None] | None = None,
    overwrite: bool = False,
    report: bool = True,
) -> dict[str, Any]:
    """Run every stage on the procedural samples; returns a JSON-ready summary.

    ``out_dir`` is built in a staging folder and swapped in whole; an existing one is replaced
    only if it is an earlier demo's unedited output, or with ``overwrite`` (docs/safety.md).
    ``report``: also write report/ (report.html; its figures need matplotlib, the report extra).
    """
    from texprep.atomic import atomic_dir
    from texprep.ownership import check_output_dir, write_record

    out = Path(out_dir)
    check_output_dir(out, "demo", overwrite=overwrite, utf8=True)  # before the work, not after
    figures = report and _have_matplotlib()  # an extra: without it the report has no figures
    say = progress or (lambda _m: None)
    with atomic_dir(out, verify=lambda: check_output_dir(out, "demo", overwrite=overwrite)) as tmp:
        pack, results = _run(tmp, out, methods, models, say)
        baked = _bake(tmp, out, say) if DEMO_BAKE in models else None
        files = _report(tmp, out, pack, methods, models, say, figures) if report else {}
        renders = _renders(tmp, out, results, say) if report else {}
        write_record(tmp, "demo")
    notes = [] if figures or not report else ["the report has no figures: pip install 'texprep[report]' for them"]
    return {
        "out_dir": str(out),
        "pack": {"name": pack.name, "roles": sorted(pack.maps), "resolution": list(pack.resolution),
                 "manifest": str(out / "sample-pack" / "material.json")},
        "results": results,
        "baked": baked,  # the bust subdivided and displaced by the sample pack (texprep.bake_job)
        "report": files,
        "renders": renders,
        "notes": notes,
    }


DEMO_BAKE = "bust"


def _bake(tmp: Path, out: Path, say: Callable[[str], None]) -> dict[str, Any]:
    from texprep.bake_job import demo_bake

    return demo_bake(tmp, out, say)


def _have_matplotlib() -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec("matplotlib") is not None
    except ValueError:  # sys.modules["matplotlib"] is None: imports of it are blocked
        return False


def _run(tmp: Path, out: Path, methods, models, say) -> tuple[Any, list[dict[str, Any]]]:
    """The demo's cells, written into ``tmp`` (staging); paths in the rows name ``out``."""
    from texprep import registry
    from texprep.ingest import ingest_pack
    from texprep.recipe import plan_from_dict
    from texprep.samples.packs import write_sample_pack

    say("writing the procedural sample pack")
    raw = tmp / "sample-pack-raw"
    write_sample_pack(raw, normal="dx")
    say("ingesting it")
    pack = ingest_pack(raw, tmp / "sample-pack", tile_size_m=DEMO_TILE_M)
    plan = plan_from_dict(demo_recipe(tmp / "sample-pack", methods, models), base=tmp, out_dir=tmp)
    results: list[dict[str, Any]] = []
    for cell in plan.cells:
        model, method = cell.values["model"], cell.values["method"]
        say(f"{model}: {method}")
        row: dict[str, Any] = {"model": model, "method": method}
        current: list[registry.Stage] = []  # the stages begun: the last one is the one that failed
        try:
            asset = registry.run(cell.stages, None, plan.ctx.with_values(**cell.values), on_stage=current.append)
        except Exception as exc:  # one failing cell must not stop the demo, a failed write must
            if current and current[-1].name in WRITERS:
                raise
            row["error"] = str(exc)
            results.append(row)
            continue
        glb = Path(asset.meta["glb"])
        m = asset.meta["metrics"]
        row.update(
            triangles=asset.mesh.n_faces,
            glb=str(out / glb.relative_to(tmp)),
            bytes=glb.stat().st_size,
            seam_vertices=asset.meta["seam_vertices"],
            l2_stretch=m["l2_stretch"],
            linf_stretch=m["linf_stretch"],
            angle_mean=m["angle"]["mean"],
            area_mean_abs_log=m["area"]["mean_abs_log"],
            flipped=m["flipped_faces"],
            charts=m["charts"],
        )
        results.append(row)
    return pack, results


def _report(tmp: Path, out: Path, pack: Any, methods, models, say, figures: bool = True) -> dict[str, str]:
    """report/ (report.json, .md, .html with figures) of the same models and methods."""
    from texprep.report.run import build_report, write_report
    from texprep.samples.models import MODELS

    meshes = [MODELS[name]().replace(name=name) for name in models]
    w, h = pack.resolution
    info = {"name": pack.name, "path": str(out / "sample-pack"), "tile_size_m": DEMO_TILE_M,
            "texel_aspect": w / h if w and h else 1.0}

    def progress(done: int, total: int, what: str) -> None:
        say(f"report: {what}")

    run = build_report(meshes, methods, tile_size=DEMO_TILE_M, pack=info, progress=progress,
                       texel_aspect=info["texel_aspect"])
    from texprep.render.sheet import demo_environment

    paths = write_report(run, tmp / "report", figures=figures, progress=progress, renders=figures, env=demo_environment(),
                         material=pack)  # the pack is staged in tmp: its final path does not exist yet
    return {k: str(out / p.relative_to(tmp)) for k, p in paths.items()}


def _renders(tmp: Path, out: Path, results: list[dict[str, Any]], say) -> dict[str, str]:
    """renders/: a contact sheet per model and mode (pbr, checker) of the cells' .glb files."""
    from texprep.render.sheet import render_sheets

    glbs = {(r["model"], r["method"]): tmp / Path(r["glb"]).relative_to(out) for r in results if "glb" in r}
    sheets = render_sheets(glbs, tmp / "renders", progress=say)
    return {name: str(out / "renders" / name) for name in sheets}
