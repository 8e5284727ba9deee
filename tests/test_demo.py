"""`texprep demo` runs every stage on procedural assets; its .glb files pass the validator."""

import json
import subprocess
import sys
from pathlib import Path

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
    steps = {s["name"]: s for s in summary["steps"]}
    assert set(steps) == {"demo-bake", "demo-transfer", "demo-web"} and not [s for s in steps.values() if "error" in s]
    glbs = [r["glb"] for r in rows] + [g for s in steps.values() for g in s["glbs"]]
    assert len(glbs) == 12 + 3  # the displaced bust, its web glb, the transfer
    reports = validate_many(glbs)
    for glb, rep in zip(glbs, reports, strict=True):
        assert problems(rep) == [], (glb, problems(rep))
    # pictures: a pbr and a checker sheet per model, every later recipe's frames, one page for all
    assert sorted(Path(p).name for p in summary["sheets"].values()) == sorted(f"{m}_{k}.png" for m in ("bust", "capsule", "torus") for k in ("pbr", "checker"))
    assert all(len(s["pictures"]) >= 2 for s in steps.values())
    _assert_index_links(out, [*summary["sheets"].values(), *(p for s in steps.values() for p in s["pictures"])])
    # the point of the tool: on the elongated bust, a real unwrap beats the naive sphere
    by = {(r["model"], r["method"]): r for r in rows}
    assert by[("bust", "atlas")]["l2_stretch"] < by[("bust", "cylindrical")]["l2_stretch"] < by[("bust", "spherical")]["l2_stretch"]


def _assert_index_links(out, pictures):
    """index.html links exactly the pictures that exist, each by a path inside the demo folder."""
    import re

    page = (out / "index.html").read_text()
    links = set(re.findall(r'<img src="([^"]+)"', page))
    assert links and all(not link.startswith(("/", "..")) and (out / link).is_file() for link in links)
    assert links == {Path(p).relative_to(out).as_posix() for p in pictures}


@pytest.mark.slow
def test_the_demo_is_its_recipes_byte_for_byte(tmp_path):

    from PIL import Image

    from texprep.demo import PIPELINES, RECIPE, STEPS

    repo = Path(__file__).resolve().parents[1]
    for recipe in (RECIPE, *(s.path() for s in STEPS)):  # the package's recipes are the files
        assert recipe.parent == PIPELINES and recipe.read_bytes() == (repo / "pipelines" / recipe.name).read_bytes()
    args = ["--set", 'inputs.sample=["bust"]', "--set", 'matrix.method=["atlas","box"]']
    a, b = tmp_path / "a", tmp_path / "b"
    code = ("import sys; from texprep.demo import run_demo; "
            "s = run_demo(sys.argv[1], models=('bust',), methods=('atlas', 'box')); "
            "sys.exit(s['exit_code'])")
    res = subprocess.run([sys.executable, "-c", code, str(a)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    runs = [[str(RECIPE), "-o", str(b), *args]]
    for step in STEPS:  # docs/recipes.md: each later recipe into its folder, reading its source in b
        sets = [] if step.source is None else ["--set", f'inputs.model="{(b / step.source).resolve()}"']
        runs.append([str(step.path()), "-o", str(b / step.folder), *sets])
    for run in runs:
        res = subprocess.run([sys.executable, "-m", "texprep", "run", *run], capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.suffix == ".glb" or p.name == "report.json")
    assert len(files) == 2 + 2 + 1 + 1  # cells, bake + web, transfer, report
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
    pngs = sorted(p.relative_to(a) for p in a.rglob("*.png") if not {"report", ".texprep-cache"} & set(p.parts))
    assert len(pngs) == 2 * 4 + 2 + 4 + 4 + 2 + 6  # cell frames, sheets, bake, transfer (one with reflections), web, the pack's maps
    for rel in pngs:  # the same pictures (pixels: a PNG's stamp names its own path)
        with Image.open(a / rel) as x, Image.open(b / rel) as y:
            assert x.size == y.size and x.tobytes() == y.tobytes(), rel
    # the table's rows are the cells' own records: one run, each cell unwrapped once
    doc = json.loads((a / "run.json").read_text())
    assert [c["status"] for c in doc["cells"]] == ["ok"] * 2
    report = json.loads((a / "report" / "report.json").read_text())
    cell = next(c for c in report["models"][0]["cells"] if c["method"] == "box")
    metrics = json.loads((a / "metrics" / "bust_box.json").read_text())["metrics"]
    assert cell["metrics"] == metrics


def test_the_index_page_keeps_a_users_file_and_links_only_inside_the_folder(tmp_path):
    from texprep.demo_index import write_index
    from texprep.errors import InputError

    (tmp_path / "sheets").mkdir()
    (tmp_path / "sheets" / "bust_pbr.png").write_bytes(b"png")
    outside = tmp_path.parent / "elsewhere.png"
    sheets = {"bust_pbr.png": str(tmp_path / "sheets" / "bust_pbr.png"), "x.png": str(outside)}
    page = write_index(tmp_path, sheets=sheets, steps=[], report={})
    assert 'src="sheets/bust_pbr.png"' in page.read_text() and "elsewhere" not in page.read_text()
    write_index(tmp_path, sheets={}, steps=[], report={})  # texprep's own page: replaced
    page.write_text(page.read_text() + "<p>my notes</p>")  # changed since: the user's now
    with pytest.raises(InputError, match="not written by texprep"):
        write_index(tmp_path, sheets={}, steps=[], report={})
    assert "my notes" in page.read_text()
    write_index(tmp_path, sheets={}, steps=[], report={}, overwrite=True)
    assert "my notes" not in page.read_text()


@pytest.mark.slow
def test_a_second_demo_resumes_and_a_users_folder_is_refused(tmp_path):
    out = tmp_path / "d"
    for args in (["--json"], []):
        res = subprocess.run([sys.executable, "-m", "texprep", "demo", "-o", str(out), *args],
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
    for run in (out / "run.json", out / "bake" / "run.json", out / "transfer" / "run.json"):
        assert {c["status"] for c in json.loads(run.read_text())["cells"]} == {"skipped"}
    # the last lines name what was written, and how to orbit it
    said = res.stdout.replace("\n", "")  # rich folds a long path over lines
    for what in ("sheets", "bake", "transfer", "web", "index.html", "texprep view"):
        assert what in said, what
    mine = tmp_path / "mine"
    (mine / "glb").mkdir(parents=True)
    (mine / "glb" / "bust_box.glb").write_bytes(b"my model")
    res = subprocess.run([sys.executable, "-m", "texprep", "demo", "-o", str(mine)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 4 and "exists and was not written by texprep" in res.stderr + res.stdout
    assert (mine / "glb" / "bust_box.glb").read_bytes() == b"my model"


@pytest.mark.slow
def test_without_the_web_extra_the_bake_recipe_leaves_out_its_web_glb(tmp_path):
    # a plain `pip install texprep` has no meshoptimizer: the demo's bake still runs, without export.web
    from texprep.batch import run_batch
    from texprep.demo import STEPS, step_plan

    plan = step_plan(STEPS[0], tmp_path, web=False)
    (cell,) = plan.cells
    assert "export.web" not in [s.name for s in cell.stages]
    assert not any(p.name.endswith("_web.glb") for p in cell.outputs)
    summary = run_batch(plan, workers=1)
    assert summary["exit_code"] == 0
    assert sorted(p.name for p in (tmp_path / "bake").glob("*.glb")) == ["bust_displaced.glb"]
    with_web = step_plan(STEPS[0], tmp_path / "w")
    assert "export.web" in [s.name for s in with_web.cells[0].stages]
