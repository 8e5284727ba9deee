"""`texprep report` and best_projection on real models: schema, HTML images, failures, exit 2."""

from __future__ import annotations

import base64
import io
import json
import re
import subprocess
import sys
from html.parser import HTMLParser

import jsonschema
import numpy as np
import pytest
import trimesh
from PIL import Image
from typer.testing import CliRunner

from texprep.cli import app
from texprep.errors import InputError
from texprep.report import build_report, load_schema, run_report
from texprep.report.best import FLIP_PENALTY, recommend
from texprep.select import best_projection
from texprep.types import Mesh

runner = CliRunner()
REAL = ["spot/spot_triangulated.obj", "max-planck.obj", "stanford-bunny.obj", "punctured-torus.obj", "suzanne.obj"]
ZERO_AREA_OBJ = "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n"  # collinear: no area


def _validate(report: dict) -> None:
    jsonschema.Draft202012Validator(load_schema()).validate(report)


def _cell(report: dict, model_id: str, method: str) -> dict:
    row = next(r for r in report["models"] if r["id"] == model_id)
    return next(c for c in row["cells"] if c["method"] == method)


class _Imgs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.srcs: list[str] = []
        self.external: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.srcs.append(a.get("src", ""))
        if tag in ("link", "script") and (a.get("href") or a.get("src")):
            self.external.append(a.get("href") or a.get("src"))


@pytest.fixture(scope="module")
def full_report(data_dir, tmp_path_factory):
    """All five real models x the projections and as-is, plus a zero-area model (xatlas: below)."""
    tmp = tmp_path_factory.mktemp("full")
    flat = tmp / "flat.obj"
    flat.write_text(ZERO_AREA_OBJ)
    out = tmp / "report"
    models = [str(data_dir / "models" / m) for m in REAL] + [str(flat)]
    methods = "spherical,cylindrical,box,as-is"
    res = runner.invoke(app, ["report", *models, "--methods", methods, "--no-figures", "--json", "-o", str(out)])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), out


def test_full_report_validates_and_keeps_going_past_a_failing_model(full_report):
    report, out = full_report
    on_disk = json.loads((out / "report.json").read_text())
    _validate(on_disk)
    _validate(report)
    assert on_disk["schema_version"] == 1
    ids = [r["id"] for r in on_disk["models"]]
    assert ids == ["spot_triangulated", "max-planck", "stanford-bunny", "punctured-torus", "suzanne", "flat"]
    # as-is works where the file has UVs of its own and is that cell's error elsewhere
    for row in on_disk["models"][:-1]:
        cell = _cell(on_disk, row["id"], "as-is")
        assert (cell["status"] == "ok") == (row["id"] in ("spot_triangulated", "punctured-torus")), cell
        assert row["has_uvs"] == (cell["status"] == "ok")
        assert cell["status"] == "ok" or "no UVs" in cell["error"]
    flat = on_disk["models"][-1]
    # each cell is the batch cell's stage list: the uv stage's own check names the zero area
    assert all(c["status"] == "error" and "zero area" in c["error"] for c in flat["cells"])
    assert flat["recommendation"]["method"] is None
    for row in on_disk["models"][:-1]:
        assert row["recommendation"]["method"] in [c["method"] for c in row["cells"] if c["status"] == "ok"]
    assert on_disk["summary"]["failed"] >= len(flat["cells"])
    md = (out / "report.md").read_text()
    assert "zero area" in md and "## stanford-bunny" in md


def test_full_report_numbers_make_sense(full_report):
    report, _out = full_report
    spot_as_is = _cell(report, "spot_triangulated", "as-is")["metrics"]
    assert spot_as_is["faces"] == 5856 and spot_as_is["flipped_faces"] <= 5 and spot_as_is["charts"] > 1
    for row in report["models"][:-1]:
        ok = {c["method"]: c["metrics"] for c in row["cells"] if c["status"] == "ok"}
        for path, winners in row["best"].items():
            if path == "l2_stretch" and winners:
                best = min(m["l2_stretch"] for m in ok.values() if m["l2_stretch"] is not None)
                assert all(ok[w]["l2_stretch"] == pytest.approx(best) for w in winners)
    # the torus's own atlas is one chart; box projection cuts it into many
    torus = {c["method"]: c["metrics"] for c in next(r for r in report["models"] if r["id"] == "punctured-torus")["cells"]}
    assert torus["as-is"]["charts"] < torus["box"]["charts"]


def test_default_methods_run_atlas_and_add_as_is_only_for_files_with_uvs(data_dir, tmp_path):
    models = [data_dir / "models" / "spot" / "spot_triangulated.obj", data_dir / "models" / "suzanne.obj"]
    report = run_report(models, tmp_path / "r", figures=False)
    _validate(report)
    spot, suzanne = report["models"]
    assert [c["method"] for c in spot["cells"]] == ["spherical", "cylindrical", "box", "atlas", "as-is"]
    assert [c["method"] for c in suzanne["cells"]] == ["spherical", "cylindrical", "box", "atlas"]
    for row in (spot, suzanne):
        m = {c["method"]: c["metrics"] for c in row["cells"]}
        assert m["atlas"] is not None, _cell(report, row["id"], "atlas")["error"]
        assert m["atlas"]["l2_stretch"] < m["spherical"]["l2_stretch"] and m["atlas"]["flipped_faces"] == 0
        assert row["recommendation"]["method"] in ("atlas", "box")


def test_figures_html_is_self_contained_and_markdown_links_exist(data_dir, tmp_path):
    models = [data_dir / "models" / "suzanne.obj", data_dir / "models" / "spot" / "spot_triangulated.obj"]
    out = tmp_path / "fig"
    report = run_report(models, out, "box,as-is,cylindrical", figures=True)
    _validate(json.loads((out / "report.json").read_text()))
    parser = _Imgs()
    parser.feed((out / "report.html").read_text())
    assert not parser.external
    ok_cells = [c for r in report["models"] for c in r["cells"] if c["status"] == "ok"]
    assert len(ok_cells) == 5  # suzanne has no UVs: its as-is cell failed
    assert len(parser.srcs) == 2 * len(ok_cells) + 1  # UV + 3D per cell, one bar chart
    for src in parser.srcs:
        assert src.startswith("data:image/png;base64,")
        img = Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1])))
        img.verify()
        assert img.format == "PNG" and img.size[0] >= 400
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", (out / "report.md").read_text())
    assert len(links) == len(parser.srcs)
    for link in links:
        assert not link.startswith("/") and (out / link).is_file()
    assert sorted(p.name for p in (out / "images").iterdir()) == sorted({link.split("/")[-1] for link in links})


def test_as_is_on_a_model_without_uvs_is_a_cell_error_not_a_crash(data_dir, tmp_path):
    out = tmp_path / "r"
    res = runner.invoke(app, ["report", str(data_dir / "models" / "suzanne.obj"), "--methods", "as-is,box", "--no-figures", "--json", "-o", str(out)])
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    assert _cell(report, "suzanne", "as-is")["status"] == "error"
    assert "no UVs" in _cell(report, "suzanne", "as-is")["error"]
    assert report["models"][0]["recommendation"]["method"] == "box"
    assert "no UVs" in (out / "report.html").read_text()


def test_nothing_measurable_exits_2_with_one_line_and_writes_nothing(tmp_path):
    flat = tmp_path / "flat.obj"
    flat.write_text(ZERO_AREA_OBJ)
    out = tmp_path / "r"
    res = subprocess.run(
        [sys.executable, "-m", "texprep", "report", str(flat), "--methods", "spherical,box", "--no-figures", "-o", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "nothing could be measured" in lines[0] and "Traceback" not in res.stderr
    assert not out.exists()


def test_bad_methods_are_rejected_before_any_work(tmp_path, data_dir):
    out = tmp_path / "r"
    res = runner.invoke(app, ["report", str(data_dir / "models" / "suzanne.obj"), "--methods", "spherical,lscm", "-o", str(out)])
    assert res.exit_code == 2
    assert "lscm" in res.output and not out.exists()


def test_degenerate_faces_are_counted_and_nan_uvs_fail_their_cell():
    box = trimesh.creation.box()
    pos = np.vstack([box.vertices, [[0, 0, 0], [1, 0, 0], [2, 0, 0]]])
    faces = np.vstack([box.faces, [[8, 9, 10]]])  # one extra zero-area face
    uv = np.zeros((len(pos), 2))
    uv[:, 0], uv[:, 1] = pos[:, 0] + pos[:, 2], pos[:, 1]
    uv[3] = np.nan
    run = build_report([Mesh(pos, faces, uvs=uv, name="boxy")], "box,as-is")
    _validate(run.report)
    assert _cell(run.report, "boxy", "box")["metrics"]["zero_area_faces"] >= 1
    as_is = _cell(run.report, "boxy", "as-is")
    assert as_is["status"] == "error" and "NaN" in as_is["error"]


def test_pack_name_is_recorded_and_its_tile_size_used(monkeypatch, data_dir, tmp_path):
    from texprep import unwrap_job
    from texprep.types import MaterialPack

    seen = []

    def fake_resolve(pack, workdir):
        seen.append(pack)
        return MaterialPack(name="denim", maps={}, resolution=(1024, 1024), tile_size_m=0.25)

    monkeypatch.setattr(unwrap_job, "resolve_pack", fake_resolve)
    model = data_dir / "models" / "suzanne.obj"
    report = run_report([model], tmp_path / "a", "box", pack="somepack", figures=False)
    assert seen == ["somepack"]
    assert report["options"]["pack"]["name"] == "denim" and report["options"]["tile_size"] == 0.25
    # texel density scales with 1 / tile size: an explicit --tile-size wins over the pack's
    other = run_report([model], tmp_path / "b", "box", pack="somepack", tile_size=1.0, figures=False)
    d_pack = _cell(report, "suzanne", "box")["metrics"]["texel_density"]["mean"]
    d_one = _cell(other, "suzanne", "box")["metrics"]["texel_density"]["mean"]
    assert d_pack == pytest.approx(4 * d_one, rel=1e-6)


@pytest.mark.parametrize("make", [lambda: trimesh.creation.cylinder(radius=0.2, height=2), lambda: trimesh.creation.capsule(radius=0.2, height=2)])
def test_best_projection_prefers_cylindrical_on_a_long_cylinder(make):
    tm = make()
    mesh = Mesh(tm.vertices, tm.faces, name="rod")
    best = best_projection(mesh, methods=("spherical", "cylindrical"), metric="L2")
    assert best.method == "cylindrical"
    assert best.results["cylindrical"]["l2_stretch"] < best.results["spherical"]["l2_stretch"]
    assert best.value == best.results["cylindrical"]["l2_stretch"] and best.layout.method == "cylindrical"
    method, results = best  # unpacks as (method, results)
    assert method == "cylindrical" and set(results) == {"spherical", "cylindrical"}


def test_best_projection_records_failures_and_refuses_when_all_fail():
    tm = trimesh.creation.cylinder(radius=0.2, height=2)
    mesh = Mesh(tm.vertices, tm.faces, name="rod")
    best = best_projection(mesh, methods=("as-is", "spherical"), metric="angle")
    assert best.method == "spherical" and "no UVs" in best.errors["as-is"] and best.metric == "angle"
    with pytest.raises(InputError, match="no UV method"):
        best_projection(mesh, methods=("as-is",))
    with pytest.raises(InputError, match="metric"):
        best_projection(mesh, metric="L3")
    flat = Mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], name="flat")
    with pytest.raises(InputError, match="zero surface area"):
        best_projection(flat)


def test_recommendation_penalises_flips_and_breaks_ties_by_charts():
    base = {"faces": 100, "flipped_faces": 0, "charts": 4, "seam_length": 2.0}
    flippy = {**base, "l2_stretch": 1.0, "flipped_faces": 10}  # 10 % flipped: score 1 + FLIP_PENALTY * 0.1
    clean = {**base, "l2_stretch": 1.5}
    rec = recommend({"flippy": flippy, "clean": clean}, ["flippy", "clean"])
    assert FLIP_PENALTY * 0.1 > 0.5 and rec["method"] == "clean"
    assert recommend({"flippy": flippy, "clean": {**clean, "l2_stretch": 2.5}}, ["flippy", "clean"])["method"] == "flippy"
    few = {**base, "l2_stretch": 1.2, "charts": 1}
    many = {**base, "l2_stretch": 1.2, "charts": 9}
    assert recommend({"many": many, "few": few}, ["many", "few"])["method"] == "few"
    assert recommend({"a": {**base, "l2_stretch": None}}, ["a"])["method"] is None


def test_3d_decimation_keeps_the_surface_and_the_face_values():
    from texprep.report.figures import decimate

    tm = trimesh.creation.icosphere(subdivisions=5)  # 20,480 faces
    pos, idx, kept = decimate(tm.vertices, tm.faces, limit=5000)
    assert 1000 < len(idx) <= 5000 and len(kept) == len(idx)
    assert kept.min() >= 0 and kept.max() < len(tm.faces) and len(np.unique(kept)) == len(kept)
    area = trimesh.Trimesh(pos, idx, process=False).area
    assert area == pytest.approx(tm.area, rel=0.1)
    same = decimate(tm.vertices, tm.faces, limit=30000)
    assert len(same[1]) == len(tm.faces)


def test_an_xatlas_crash_is_that_cells_error_and_gltf_uvs_report_as_is(monkeypatch, data_dir, tmp_path):
    from texprep.errors import NativeCrash
    from texprep.geometry import unwrap as unwrap_mod

    real_project = unwrap_mod.project

    def crashy(mesh, options=None, **kw):
        if options is not None and options.method == "xatlas":
            raise NativeCrash("xatlas child process died (signal 11)")
        return real_project(mesh, options, **kw)

    monkeypatch.setattr(unwrap_mod, "project", crashy)
    model = data_dir / "models" / "polyhaven" / "crowbar_01" / "crowbar_01_1k.gltf"
    report = run_report([model], tmp_path / "r", "xatlas,box,as-is", figures=False)
    _validate(report)
    crash = _cell(report, "crowbar_01_1k", "xatlas")
    assert crash["status"] == "error" and crash["error_type"] == "NativeCrash" and "signal 11" in crash["error"]
    as_is = _cell(report, "crowbar_01_1k", "as-is")
    assert as_is["status"] == "ok" and as_is["metrics"]["faces"] == 2300
    assert report["models"][0]["recommendation"]["method"] in ("box", "as-is")
    assert "signal 11" in (tmp_path / "r" / "report.md").read_text()
