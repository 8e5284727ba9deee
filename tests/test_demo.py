"""`texprep demo` runs every stage on procedural assets; its .glb files pass the validator."""

import json
import subprocess
import sys

import pytest
from gltf_validator import problems, validate_many


@pytest.mark.slow
def test_demo_runs_end_to_end_and_every_glb_is_valid(tmp_path):
    out = tmp_path / "demo"
    res = subprocess.run(
        [sys.executable, "-m", "texprep", "demo", "-o", str(out), "--json"],
        capture_output=True, text=True, timeout=300,
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    manifest = json.loads((out / "sample-pack" / "material.json").read_text())
    assert {"albedo", "normal", "arm"} <= set(manifest["maps"])
    rows = summary["results"]
    assert len(rows) == 12 and not [r for r in rows if "error" in r]
    reports = validate_many([r["glb"] for r in rows])
    for r, rep in zip(rows, reports, strict=True):
        assert problems(rep) == [], (r["glb"], problems(rep))
    # the point of the tool: on the elongated bust, a real unwrap beats the naive sphere
    by = {(r["model"], r["method"]): r for r in rows}
    assert by[("bust", "atlas")]["l2_stretch"] < by[("bust", "cylindrical")]["l2_stretch"] < by[("bust", "spherical")]["l2_stretch"]


@pytest.mark.slow
def test_the_demo_is_its_recipe_byte_for_byte(tmp_path):
    from pathlib import Path

    from texprep.demo import RECIPE

    repo = Path(__file__).resolve().parents[1]
    assert RECIPE.read_bytes() == (repo / "pipelines" / "demo.toml").read_bytes()  # the package's is the file
    args = ["--set", 'inputs.sample=["capsule","torus"]', "--set", 'matrix.method=["box","spherical"]']
    a, b = tmp_path / "a", tmp_path / "b"
    code = ("import sys; from texprep.demo import run_demo; "
            "s = run_demo(sys.argv[1], models=('capsule', 'torus'), methods=('box', 'spherical')); "
            "sys.exit(s['exit_code'])")
    res = subprocess.run([sys.executable, "-c", code, str(a)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    res = subprocess.run([sys.executable, "-m", "texprep", "run", str(RECIPE), "-o", str(b), *args],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.suffix == ".glb" or p.name == "report.json")
    assert len(files) == 5
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
    # the table's rows are the cells' own records: one run, each cell unwrapped once
    doc = json.loads((a / "run.json").read_text())
    assert [c["status"] for c in doc["cells"]] == ["ok"] * 4
    report = json.loads((a / "report" / "report.json").read_text())
    cell = next(c for c in report["models"][0]["cells"] if c["method"] == "box")
    metrics = json.loads((a / "metrics" / "capsule_box.json").read_text())["metrics"]
    assert cell["metrics"] == metrics


@pytest.mark.slow
def test_a_second_demo_resumes_and_a_users_folder_is_refused(tmp_path):
    out = tmp_path / "d"
    for expect in (0, 0):
        res = subprocess.run([sys.executable, "-m", "texprep", "demo", "-o", str(out), "--json"],
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == expect, res.stderr
    doc = json.loads((out / "run.json").read_text())
    assert {c["status"] for c in doc["cells"]} == {"skipped"}
    mine = tmp_path / "mine"
    (mine / "glb").mkdir(parents=True)
    (mine / "glb" / "bust_box.glb").write_bytes(b"my model")
    res = subprocess.run([sys.executable, "-m", "texprep", "demo", "-o", str(mine)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 4 and "exists and was not written by texprep" in res.stderr + res.stdout
    assert (mine / "glb" / "bust_box.glb").read_bytes() == b"my model"
