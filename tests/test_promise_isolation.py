"""Crash isolation end to end: a mesh that really crashes xatlas natively, through every command.

The crasher is trimesh's icosphere(subdivisions=6): xatlas 0.0.11 segfaults on it (subdivisions
5 and lower unwrap). If a future xatlas stops crashing, test_the_crasher_still_crashes_inline
fails first and says so: find another crasher rather than let these tests pass vacuously.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh

CRASH_LINE = "ico6.obj: native crash (signal SIGSEGV)"


def _texprep(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "texprep", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    """A folder with ico6.obj (crashes xatlas) and ico1.obj (unwraps): small, fast to load."""
    root = tmp_path_factory.mktemp("crash-models")
    trimesh.creation.icosphere(subdivisions=6).export(root / "ico6.obj")
    trimesh.creation.icosphere(subdivisions=1).export(root / "ico1.obj")
    return root


def test_the_crasher_still_crashes_inline(models):
    # without texprep's child process the interpreter itself dies by SIGSEGV
    code = (
        "import sys, trimesh, xatlas\n"
        "m = trimesh.load(sys.argv[1], process=False, force='mesh')\n"
        "xatlas.parametrize(m.vertices, m.faces)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(models / "ico6.obj")], capture_output=True, timeout=120
    )
    assert done.returncode == -11, "xatlas no longer crashes on icosphere(6): find another crasher"


def test_unwrap_xatlas_crash_is_one_line_exit_3_and_writes_nothing(models, tmp_path):
    out = tmp_path / "ico6.glb"
    res = _texprep("unwrap", "ico6.obj", "--method", "xatlas", "-o", str(out), cwd=models)
    assert res.returncode == 3, res.stderr
    assert _lines(res.stderr) == [f"error: {CRASH_LINE}"]
    assert res.stdout == "" and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_unwrap_auto_survives_the_crash_and_records_it(models, tmp_path):
    # auto compares candidates: xatlas crashing is that candidate's error, the best other one
    # wins (the CLI's auto compares atlas; a recipe's uv.auto can name xatlas, as here)
    code = (
        "import json, sys\n"
        "import texprep.stages\n"
        "from texprep import registry\n"
        "stages = [registry.make('load', path=sys.argv[1]),\n"
        "          registry.make('uv.auto', methods=('spherical', 'cylindrical', 'box', 'xatlas'))]\n"
        "asset = registry.run(stages)\n"
        "print(json.dumps({'auto': asset.uv.stats['auto'], 'method': asset.uv.method}))\n"
    )
    res = subprocess.run([sys.executable, "-c", code, "ico6.obj"], capture_output=True, text=True,
                         cwd=models, timeout=300)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    auto = summary["auto"]
    assert auto["errors"] == {"xatlas": CRASH_LINE}
    assert "xatlas" not in auto["values"] and set(auto["values"]) == {"spherical", "cylindrical", "box"}
    assert summary["method"] == auto["chosen"] == min(auto["values"], key=auto["values"].get)
    # and the command line's auto, whose chart candidate is atlas, unwraps the crasher
    out = tmp_path / "auto.glb"
    res = _texprep("unwrap", "ico6.obj", "--method", "auto", "--no-tangents", "--json", "-o", str(out), cwd=models)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["uv_stats"]["auto"]["errors"] == {}
    assert out.read_bytes()[:4] == b"glTF"


@pytest.mark.slow
def test_report_records_the_crash_for_that_cell_only(models, tmp_path):
    out = tmp_path / "rep"
    res = _texprep(
        "report", "ico6.obj", "ico1.obj", "--methods", "box,xatlas", "--no-figures", "-o", str(out), cwd=models
    )
    assert res.returncode == 0, res.stderr  # per-cell failures never stop a report (docs/report.md)
    assert "3 measured, 1 failed" in res.stdout
    report = json.loads((out / "report.json").read_text())
    cells = {(m["id"], c["method"]): c for m in report["models"] for c in m["cells"]}
    crash = cells.pop(("ico6", "xatlas"))
    assert crash["status"] == "error" and crash["error_type"] == "NativeCrash"
    # the cell is a batch cell: the crash is labelled with the model's file name, as unwrap labels it
    assert crash["error"] == CRASH_LINE and crash["metrics"] is None
    assert set(cells) == {("ico6", "box"), ("ico1", "box"), ("ico1", "xatlas")}
    for cell in cells.values():
        assert cell["status"] == "ok" and cell["metrics"]["l2_stretch"] >= 1.0


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
def test_batch_run_fails_the_crashing_cell_and_finishes_the_rest(models, tmp_path, workers):
    # --workers 1 runs cells in a plain loop in this process: only isolation keeps it alive
    recipe = tmp_path / "crash.toml"
    recipe.write_text(
        'name = "crash"\n'
        f'[inputs]\nmodel = ["{models / "ico6.obj"}", "{models / "ico1.obj"}"]\n'
        '[matrix]\nmethod = ["xatlas"]\n'
        '[[stage]]\nuse = "load"\n[[stage]]\nuse = "uv.{method}"\n[[stage]]\nuse = "export.glb"\n'
    )
    out = tmp_path / "batch"
    res = _texprep("run", str(recipe), "-o", str(out), "--workers", workers, cwd=tmp_path)
    assert res.returncode == 4, res.stderr  # 4: some cells failed
    assert "1 ok" in res.stdout and "1 failed" in res.stdout and "Traceback" not in res.stderr
    run = json.loads((out / "run.json").read_text())
    status = {c["id"]: (c["status"], c.get("error")) for c in run["cells"]}
    assert status == {"ico6__xatlas": ("failed", CRASH_LINE), "ico1__xatlas": ("ok", None)}
    assert run["summary"]["ok"] == 1 and run["summary"]["failed"] == 1
    assert (out / "ico1_xatlas.glb").read_bytes()[:4] == b"glTF"
    assert not (out / "ico6_xatlas.glb").exists()


@pytest.mark.parametrize(
    "call",
    [
        "from texprep.geometry.xatlas_unwrap import xatlas_layout as f; f(mesh)",
        "from texprep.geometry.unwrap import project; from texprep.uv_options import uv_options; "
        "project(mesh, uv_options('xatlas'))",
    ],
)
def test_library_defaults_isolate_xatlas(models, call):
    # run in a throwaway interpreter: if the default were in-process it would die, not pytest
    code = (
        "import sys, trimesh\nfrom texprep.errors import NativeCrash\nfrom texprep.types import Mesh\n"
        "tm = trimesh.load(sys.argv[1], process=False, force='mesh')\n"
        "mesh = Mesh(tm.vertices, tm.faces, name='ico6.obj')\n"
        f"try:\n    {call}\nexcept NativeCrash as exc:\n    print('CRASH', exc)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(models / "ico6.obj")], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    out = done.stdout.strip()
    assert out.startswith("CRASH ") and "ico6.obj" in out and out.endswith(": native crash (signal SIGSEGV)"), out
