"""`texprep report` is a batch (issue 19): its cells are pipelines/report.toml's stages, the
step report.write aggregates them, and the numbers are those of the old in-memory road."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from texprep.report import build_report, run_report
from texprep.report.batch import report_plan

pytestmark = pytest.mark.slow


@pytest.fixture
def two_named_m(data_dir, tmp_path):
    """Two different model files both named m.obj, in two folders."""
    a, b = tmp_path / "a" / "m.obj", tmp_path / "b" / "m.obj"
    for src, dst in ((data_dir / "models" / "suzanne.obj", a), (data_dir / "models" / "punctured-torus.obj", b)):
        dst.parent.mkdir()
        shutil.copy(src, dst)
    return a, b


def test_the_plan_is_the_recipe_cells_then_report_write(two_named_m, tmp_path):
    a, b = two_named_m
    plan = report_plan([a, b], [("box", "as-is"), ("spherical",)], tmp_path / "work", tile_size=0.5,
                       step={"folder": "report", "methods": "default"})
    assert [c.id for c in plan.cells] == ["m__box", "m__as-is", "m-2__spherical"]
    assert [s.name for s in plan.cells[0].stages] == ["load", "uv.box", "metrics", "export.glb"]
    assert plan.cells[0].stages[1].options.tile_size == 0.5
    assert plan.cells[2].stages[0].options.path == b  # the path as given, not resolved
    assert len({p for c in plan.cells for p in c.outputs}) == 2 * len(plan.cells)  # no two cells share a file
    assert [s.name for s in plan.after] == ["report.write"]


def test_two_models_of_one_name_get_their_own_rows_and_only_the_report_lands(two_named_m, tmp_path):
    a, b = two_named_m
    out = tmp_path / "out"
    report = run_report([a, b], out, "box,spherical", figures=False)
    assert [(r["id"], r["name"], r["path"]) for r in report["models"]] == [("m", "m", str(a)), ("m-2", "m", str(b))]
    assert report["models"][0]["faces"] != report["models"][1]["faces"]
    assert report["options"]["methods"] == ["box", "spherical"] and report["summary"]["ok"] == 4
    # the cells' glbs, metrics files and run.json stay in the work folder
    assert sorted(p.name for p in out.iterdir()) == [".texprep-output.json", "report.html", "report.json",
                                                     "report.md", "timings.json"]
    timings = json.loads((out / "timings.json").read_text())
    assert set(timings["cells"]) == {"m", "m-2"} and timings["total_s"] > 0
    # the same cells measured in memory (build_report, select.measure_method) give the same numbers
    from texprep.geometry.io import load_mesh

    old = build_report([load_mesh(a), load_mesh(b)], "box,spherical", keep_geometry=False).report
    for new_row, old_row in zip(report["models"], old["models"], strict=True):
        for new_cell, old_cell in zip(new_row["cells"], old_row["cells"], strict=True):
            assert new_cell["method"] == old_cell["method"]
            for key in ("l2_stretch", "linf_stretch", "flipped_faces", "charts", "uv_overlap"):
                assert new_cell["metrics"][key] == pytest.approx(old_cell["metrics"][key], rel=1e-9), key
        assert new_row["recommendation"] == old_row["recommendation"]


def test_default_methods_are_recorded_as_not_given(data_dir, tmp_path):
    model = tmp_path / "suzanne.obj"
    shutil.copy(data_dir / "models" / "suzanne.obj", model)
    report = run_report([model], tmp_path / "out", figures=False)
    assert report["options"]["methods"] is None
    assert [c["method"] for c in report["models"][0]["cells"]] == ["spherical", "cylindrical", "box", "atlas"]
    assert Path(report["files"]["json"]).is_file()
