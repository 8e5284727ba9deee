"""`texprep report` with renders: pbr and checker pictures per cell, screen-space metrics, --env,
--no-renders, and a report that is still written (with a note) when EGL is missing."""

from __future__ import annotations

import json

import jsonschema
import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from texprep.cli import app
from texprep.errors import InputError
from texprep.report import load_schema

runner = CliRunner()


def _report(args: list[str]) -> dict:
    res = runner.invoke(app, ["report", *args, "--no-figures", "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    jsonschema.Draft202012Validator(load_schema()).validate(report)
    return report


@pytest.fixture(scope="module")
def rendered(data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("rendered") / "report"
    model = str(data_dir / "models" / "suzanne.obj")
    return _report([model, "--methods", "spherical,xatlas", "-o", str(out)]), out


def test_every_cell_has_a_pbr_and_a_checker_render_of_the_model(rendered):
    report, out = rendered
    assert report["renders"]["note"] is None and report["renders"]["environment"] == "generated sky"
    assert "llvmpipe" in report["renders"]["renderer"] or report["renders"]["renderer"]
    for cell in report["models"][0]["cells"]:
        shots = cell["renders"]
        pbr = np.asarray(Image.open(out / shots["pbr"])).astype(float)
        checker = np.asarray(Image.open(out / shots["checker"])).astype(float)
        assert pbr.shape == checker.shape == (384, 384, 3)
        grey = np.all(np.abs(checker - checker[0, 0]) < 2, axis=2)  # the checker background
        covered = ~grey
        assert 0.1 < covered.mean() < 0.9  # the model fills the frame without overflowing it
        assert checker[covered].std() > 40  # light and dark squares on the model
        # the pbr picture differs from its sky where the model is
        assert np.abs(pbr[covered] - pbr[0, 0]).mean() > 10


def test_screen_metrics_rank_methods_like_the_mesh_metrics(rendered):
    report, _ = rendered
    cells = {c["method"]: c for c in report["models"][0]["cells"]}
    screen = {m: c["screen_metrics"]["three-quarter"] for m, c in cells.items()}
    for s in screen.values():
        assert s["pixels"] > 10000 and s["l2_stretch"] >= 1.0 and s["angle"]["mean"] >= 1.0
        assert s["linf_stretch"] >= s["l2_stretch"]
    assert screen["xatlas"]["l2_stretch"] < screen["spherical"]["l2_stretch"]
    # xatlas is near-isometric: what the camera sees is close to the whole mesh's figure
    mesh_l2 = cells["xatlas"]["metrics"]["l2_stretch"]
    assert abs(screen["xatlas"]["l2_stretch"] - mesh_l2) / mesh_l2 < 0.1


def test_markdown_and_html_show_the_renders_and_the_screen_table(rendered):
    report, out = rendered
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for cell in report["models"][0]["cells"]:
        assert f"({cell['renders']['pbr']})" in md and f"({cell['renders']['checker']})" in md
        assert f'alt="{cell["method"]} pbr render"' in html
    assert "Screen space (as the camera sees it)" in md and "| xatlas | three-quarter |" in md
    assert html.count("data:image/png;base64,") == 4


def test_no_renders_skips_pictures_and_screen_metrics(data_dir, tmp_path):
    report = _report([str(data_dir / "models" / "sphere.ply"), "--methods", "spherical", "--no-renders",
                      "-o", str(tmp_path / "r")])
    assert "renders" not in report
    assert "renders" not in report["models"][0]["cells"][0]
    assert not list((tmp_path / "r").rglob("*_pbr.png"))


def test_env_option_lights_the_pbr_render_with_that_map(data_dir, tmp_path):
    env = data_dir / "envmaps" / "venice_sunset_1k.hdr"
    report = _report([str(data_dir / "models" / "sphere.ply"), "--methods", "spherical", "--env", str(env),
                      "-o", str(tmp_path / "r")])
    assert report["renders"]["environment"] == env.name
    sky = report["models"][0]["cells"][0]["renders"]["pbr"]
    assert (tmp_path / "r" / sky).stat().st_size > 1000


@pytest.mark.parametrize("env, words", [("missing.hdr", "no such environment map"), ("corrupt.hdr", "corrupt.hdr")])
def test_a_bad_env_is_one_line_exit_2_and_nothing_written(data_dir, tmp_path, env, words):
    (tmp_path / "corrupt.hdr").write_bytes(b"#?RADIANCE\nthis is not a picture\n")
    out = tmp_path / "r"
    res = runner.invoke(app, ["report", str(data_dir / "models" / "sphere.ply"), "--methods", "spherical",
                              "--env", str(tmp_path / env), "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert words in res.output and len(res.output.strip().splitlines()) == 1
    assert not out.exists()


def test_without_egl_the_report_is_written_with_a_one_line_note(data_dir, tmp_path, monkeypatch):
    from texprep.render import gl

    def no_egl():
        raise InputError(gl.NO_EGL)

    monkeypatch.setattr(gl, "context", no_egl)  # the environment's fault, not the report's
    res = runner.invoke(app, ["report", str(data_dir / "models" / "sphere.ply"), "--methods", "spherical",
                              "--no-figures", "-o", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    jsonschema.Draft202012Validator(load_schema()).validate(report)
    assert report["renders"]["note"].startswith("renders skipped: cannot create an OpenGL context")
    assert "renders skipped" in res.output and "renders skipped" in (tmp_path / "r" / "report.md").read_text()
    assert not list((tmp_path / "r").rglob("*_pbr.png"))


def test_library_report_of_an_in_memory_mesh_renders_when_asked(tmp_path):
    from texprep.report import run_report
    from texprep.samples.models import torus

    report = run_report([torus()], tmp_path / "r", "cylindrical,box", figures=False, renders=True)
    jsonschema.Draft202012Validator(load_schema()).validate(report)
    cells = report["models"][0]["cells"]
    assert all((tmp_path / "r" / c["renders"]["checker"]).is_file() for c in cells)
    # the torus seen from three-quarter: every method shows a good part of its faces
    assert all(c["screen_metrics"]["three-quarter"]["faces_seen"] > 0.2 * report["models"][0]["faces"] for c in cells)
    plain = run_report([torus()], tmp_path / "plain", "box", figures=False)  # the library default: no renders
    assert "renders" not in plain
