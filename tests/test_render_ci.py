"""Batch preview renders in CI: `texprep run pipelines/previews.toml` writes one labelled contact
sheet per model and mode (methods x views) from real data; one sheet is compared with
tests/golden/ (tests/golden_images.py: RMS/max, a diff image on failure, TEXPREP_REBASELINE=1)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from golden_images import compare_golden
from PIL import Image
from typer.testing import CliRunner

from texprep.cli import app
from texprep.render.sheet import LABEL

RECIPE = Path(__file__).parent.parent / "pipelines" / "previews.toml"
MODELS = ("suzanne", "spot_triangulated", "punctured-torus")
TILE, LEFT = 160, 90  # the recipe's size; the sheet's label column
runner = CliRunner()


def _run(out: Path, *extra: str) -> dict:
    res = runner.invoke(app, ["run", str(RECIPE), "-o", str(out), "--workers", "2", "--json", *extra])
    assert res.exit_code in (0, 4), res.output
    return json.loads(res.stdout)


@pytest.fixture(scope="module")
def previews(data_dir, tmp_path_factory, monkeypatch_module):
    monkeypatch_module.setenv("TEXPREP_DATA", str(data_dir))
    out = tmp_path_factory.mktemp("previews") / "out"
    return _run(out), out


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as mp:
        yield mp


def test_previews_write_one_sheet_per_model_and_mode(previews):
    summary, out = previews
    assert summary["summary"]["ok"] == 6 and summary["exit_code"] == 0
    assert sorted(summary["batch"]["render.sheets"]) == sorted(f"sheets/{m}_{k}.png" for m in MODELS for k in ("pbr", "checker"))
    for rel in summary["batch"]["render.sheets"]:
        sheet = np.asarray(Image.open(out / rel))
        assert sheet.shape == (2 * LABEL + 2 * TILE, LEFT + 2 * TILE, 3)  # 2 methods x 2 views
        for i in range(2):
            for j in range(2):
                tile = sheet[2 * LABEL + i * TILE:2 * LABEL + (i + 1) * TILE, LEFT + j * TILE:LEFT + (j + 1) * TILE]
                assert tile.std() > 10  # every cell holds a rendered model
    assert (out / "sheets" / ".texprep-output.json").is_file()


def test_checker_sheet_matches_its_golden_image(previews, tmp_path):
    _, out = previews
    compare_golden("previews_spot_checker", np.asarray(Image.open(out / "sheets" / "spot_triangulated_checker.png")),
                   tmp_path)


def test_a_failed_cell_is_marked_on_its_sheet_and_the_rest_completes(data_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("TEXPREP_DATA", str(data_dir))
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nf 1 2 3\n")  # a face naming vertices that do not exist
    models = json.dumps([str(data_dir / "models" / "suzanne.obj"), str(bad)])
    summary = _run(tmp_path / "out", "--set", 'matrix.method=["box"]', "--set", f"inputs.model={models}")
    assert summary["exit_code"] == 4 and summary["summary"]["failed"] == 1 and summary["summary"]["ok"] == 1
    good = np.asarray(Image.open(tmp_path / "out" / "sheets" / "suzanne_pbr.png")).astype(int)
    failed = np.asarray(Image.open(tmp_path / "out" / "sheets" / "broken_pbr.png")).astype(int)
    for sheet in (good, failed):
        assert sheet.shape == (2 * LABEL + TILE, LEFT + 2 * TILE, 3)  # 1 method x 2 views
    for j in range(2):
        cols = slice(LEFT + j * TILE, LEFT + (j + 1) * TILE)
        assert good[2 * LABEL:, cols].std() > 10
        cell = failed[2 * LABEL:, cols]
        assert ((cell[..., 0] - cell[..., 1]) > 150).sum() > TILE  # the red cross


def test_a_second_run_resumes_and_rebuilds_the_same_sheets(previews):
    summary, out = previews
    before = (out / "sheets" / "suzanne_checker.png").read_bytes()
    again = _run(out)
    assert again["summary"]["skipped"] == 6
    assert (out / "sheets" / "suzanne_checker.png").read_bytes() == before
