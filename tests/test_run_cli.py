"""`texprep run`: every recipe in pipelines/ runs on small inputs; plans, summaries, exit codes."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from gltf_validator import validate_many
from typer.testing import CliRunner

from texprep.cli import app
from texprep.samples.packs import write_sample_pack

REPO = Path(__file__).resolve().parents[1]
PIPELINES = REPO / "pipelines"
TIMEOUT = 600
runner = CliRunner()

CUBE_OBJ = """v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8
"""


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "texprep", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=TIMEOUT)


def _glb_json(path):
    raw = Path(path).read_bytes()
    (length,) = struct.unpack_from("<I", raw, 12)
    return json.loads(raw[20 : 20 + length])


def _glb_content(path):
    """JSON (without the asset.extras.texprep stamp, which names the writing command) and BIN bytes."""
    raw = Path(path).read_bytes()
    (length,) = struct.unpack_from("<I", raw, 12)
    doc = json.loads(raw[20 : 20 + length])
    doc["asset"].get("extras", {}).pop("texprep", None)
    return doc, raw[20 + length :]


def _assert_clean(paths):
    for path, report in zip(paths, validate_many(paths), strict=True):
        issues = report["issues"]
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, (path, issues["messages"])


def _run_json(out):
    return json.loads((out / "run.json").read_text())


def _all_outputs(out):
    doc = _run_json(out)
    assert doc["summary"]["failed"] == 0, [c.get("error") for c in doc["cells"]]
    return [out / o["path"] for c in doc["cells"] for o in c["outputs"]]


def test_help_has_examples_and_exit_codes():
    res = runner.invoke(app, ["run", "--help"], terminal_width=120)
    assert res.exit_code == 0 and "Example" in res.output and "texprep run pipelines/" in res.output
    assert "4 some cells failed" in res.output


@pytest.mark.slow
def test_demo_recipe_runs_on_small_samples(tmp_path):
    out = tmp_path / "demo"
    res = _run("run", str(PIPELINES / "demo.toml"), "-o", str(out), "--workers", "1",
               "--set", 'inputs.sample=["capsule"]', "--set", 'matrix.method=["box", "cylindrical"]',
               "--set", "stage.2.sample_size=32")
    assert res.returncode == 0, res.stderr
    assert "2 cells: 2 ok" in res.stdout
    outputs = _all_outputs(out)
    glbs = sorted(p for p in outputs if p.suffix == ".glb")
    assert [p.relative_to(out).as_posix() for p in glbs] == ["glb/capsule_box.glb", "glb/capsule_cylindrical.glb"]
    _assert_clean(glbs)
    metrics = json.loads((out / "metrics" / "capsule_box.json").read_text())
    assert metrics["method"] == "box" and metrics["metrics"]["l2_stretch"] >= 1.0
    assert _glb_json(glbs[0])["materials"][0]["normalTexture"]["texCoord"] == 0


def test_models_recipe_runs_every_model_of_a_folder(tmp_path, data_dir):
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    out = tmp_path / "models"
    res = _run("run", str(PIPELINES / "models.toml"), "-o", str(out), "--workers", "1",
               "--set", f'inputs.model=["{data_dir}/models/sphere.ply", "{tmp_path}/*.obj"]',
               "--set", 'matrix.method=["box", "spherical"]')
    assert res.returncode == 0, res.stderr
    doc = _run_json(out)
    assert [c["id"] for c in doc["cells"]] == ["sphere__box", "sphere__spherical", "cube__box", "cube__spherical"]
    outputs = _all_outputs(out)
    assert len(outputs) == 8 and all(p.is_file() for p in outputs)
    _assert_clean([p for p in outputs if p.suffix == ".glb"])
    report = json.loads((out / "sphere_spherical.metrics.json").read_text())
    assert report["values"] == {"model": "sphere", "method": "spherical"}


def test_packs_recipe_applies_every_pack_to_one_model(tmp_path, data_dir):
    for name, seed in (("bricks", 1), ("tiles", 2)):
        write_sample_pack(tmp_path / "packs" / name, name=name, size=32, seed=seed, normal="gl")
    out = tmp_path / "packs-out"
    res = _run("run", str(PIPELINES / "packs.toml"), "-o", str(out), "--workers", "2",
               "--set", f'inputs.model="{data_dir}/models/sphere.ply"',
               "--set", f'inputs.pack="{tmp_path}/packs/*/"')
    assert res.returncode == 0, res.stderr
    glbs = _all_outputs(out)
    assert [p.name for p in glbs] == ["sphere_bricks.glb", "sphere_tiles.glb"]
    _assert_clean(glbs)
    names = [_glb_json(p)["materials"][0]["name"] for p in glbs]
    assert names == ["bricks", "tiles"]
    assert glbs[0].read_bytes() != glbs[1].read_bytes()
    cached = sorted(p.name.split("-")[0] for p in (out / ".texprep-cache" / "packs").iterdir())
    assert cached == ["bricks", "tiles"]


@pytest.mark.slow
def test_demo_recipe_gives_the_demo_commands_bytes(tmp_path):
    from texprep.demo import run_demo

    run_demo(tmp_path / "cmd", models=("capsule",), methods=("box",))
    res = _run("run", str(PIPELINES / "demo.toml"), "-o", str(tmp_path / "recipe"), "--workers", "1",
               "--set", 'inputs.sample=["capsule"]', "--set", 'matrix.method=["box"]')
    assert res.returncode == 0, res.stderr
    cmd = _glb_content(tmp_path / "cmd" / "glb" / "capsule_box.glb")
    assert _glb_content(tmp_path / "recipe" / "glb" / "capsule_box.glb") == cmd


def test_models_recipe_gives_the_unwrap_commands_bytes(tmp_path, data_dir):
    sphere = data_dir / "models" / "sphere.ply"
    res = _run("unwrap", str(sphere), "--method", "cylindrical", "-o", str(tmp_path / "cmd.glb"))
    assert res.returncode == 0, res.stderr
    res = _run("run", str(PIPELINES / "models.toml"), "-o", str(tmp_path / "r"), "--workers", "1",
               "--set", f'inputs.model="{sphere}"', "--set", 'matrix.method=["cylindrical"]')
    assert res.returncode == 0, res.stderr
    assert _glb_content(tmp_path / "r" / "sphere_cylindrical.glb") == _glb_content(tmp_path / "cmd.glb")


@pytest.mark.slow
def test_two_runs_give_the_same_bytes(tmp_path):
    args = ["--set", 'inputs.sample=["torus"]', "--set", 'matrix.method=["spherical"]', "--set", "stage.2.sample_size=16",
            "--workers", "1"]
    for name in ("a", "b"):
        assert _run("run", str(PIPELINES / "demo.toml"), "-o", str(tmp_path / name), *args).returncode == 0
    for rel in ("glb/torus_spherical.glb", "metrics/torus_spherical.json"):
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes()


def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path):
    out = tmp_path / "never"
    res = runner.invoke(app, ["run", str(PIPELINES / "demo.toml"), "-o", str(out), "--dry-run",
                              "--set", 'matrix.method=["box"]'])
    assert res.exit_code == 0, res.output
    assert "recipe demo: 3 cells" in res.output
    for line in ("bust__box", "capsule__box", "torus__box", "material.ingest (sample=tiles, tile_size_m=0.25)",
                 "uv.box", "tangents", str(out / "glb" / "torus_box.glb")):
        assert line in res.output
    res = runner.invoke(app, ["run", str(PIPELINES / "demo.toml"), "-o", str(out), "--dry-run", "--json"])
    plan = json.loads(res.output)
    assert len(plan["cells"]) == 12 and plan["cells"][0]["stages"][2] == {
        "use": "uv.spherical", "tile_size": None, "repeat": None, "center": None, "axis": "auto",
        "texel_aspect": None, "uv_set": 0}
    assert not out.exists()


def test_bad_recipe_is_one_line_exit_2_nothing_written(tmp_path):
    out = tmp_path / "out"
    res = _run("run", str(PIPELINES / "demo.toml"), "-o", str(out), "--set", "stage.3.tile_sise=0.5")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "demo.toml" in lines[0] and "stage 3" in lines[0] and "'tile_size'" in lines[0]
    assert not out.exists()
    res = _run("run", str(tmp_path / "missing.toml"))
    assert res.returncode == 2 and "missing.toml: recipe not found" in res.stderr


def test_failing_cells_are_recorded_and_exit_4(tmp_path):
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)  # no UVs: "as-is" has nothing to keep
    out = tmp_path / "out"
    res = _run("run", str(PIPELINES / "models.toml"), "-o", str(out), "--workers", "1", "--json",
               "--set", f'inputs.model="{tmp_path}/cube.obj"', "--set", 'matrix.method=["as-is", "box"]')
    assert res.returncode == 4, res.stderr
    summary = json.loads(res.stdout)
    assert summary["summary"]["failed"] == 1 and summary["summary"]["ok"] == 1
    failed = next(c for c in summary["cells"] if c["status"] == "failed")
    assert failed["id"] == "cube__as-is" and "no UVs" in failed["error"]
    assert (out / "cube_box.glb").is_file() and not (out / "cube_as-is.glb").exists()


@pytest.mark.parametrize("bad", ['inputs.model="nowhere/*.obj"', 'inputs.pack="no-such-pack"'])
def test_missing_inputs_are_exit_2(tmp_path, bad):
    res = _run("run", str(PIPELINES / "models.toml"), "-o", str(tmp_path / "o"), "--set", bad)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_the_report_recipe_aggregates_its_cells_into_one_report(tmp_path, data_dir):
    out = tmp_path / "r"
    res = _run("run", str(PIPELINES / "report.toml"), "-o", str(out), "--workers", "1",
               "--set", 'inputs.model=["' + str(data_dir / "models" / "suzanne.obj") + '"]',
               "--set", 'matrix.method=["box","spherical"]')
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "report" / "report.json").read_text())
    assert report["methods"] == ["box", "spherical"] and report["summary"]["ok"] == 2
    for cell in report["models"][0]["cells"]:
        written = json.loads((out / "metrics" / f"suzanne_{cell['method']}.json").read_text())
        assert cell["metrics"] == written["metrics"]  # the cells' own numbers, not measured again
    assert report["models"][0]["recommendation"]["method"] == "box"
    assert _run_json(out)["batch"]["report.write"]["json"] == str(out / "report" / "report.json")
