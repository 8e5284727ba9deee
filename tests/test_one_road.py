"""One road (issue #8): every command runs registered stages through the one runner.

No upward imports from geometry/metrics, no lambda stages, a CLI command and its recipe give
the same bytes, the report gives the same bytes twice, errors name parameters in the library
and flags in the CLI.
"""

from __future__ import annotations

import ast
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

import texprep
from texprep.errors import InputError

PKG = Path(texprep.__file__).parent
UPWARD = ("texprep.report", "texprep.select", "texprep.stages", "texprep.cli", "texprep.batch")
TIMEOUT = 300


def _imports(path: Path, root: Path = PKG.parent) -> list[tuple[int, str]]:
    """Every module ``path`` imports (absolute names; relative ones resolved), with its line."""
    tree = ast.parse(path.read_text("utf-8"), str(path))
    package = ".".join(path.relative_to(root).with_suffix("").parts[:-1])
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, *([base] if base else [])])
            out += [(node.lineno, base)] + [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return out


def test_geometry_and_metrics_never_import_upward():
    files = sorted((PKG / "geometry").rglob("*.py")) + sorted((PKG / "metrics").rglob("*.py"))
    assert len(files) > 10  # the walk found the packages
    bad = [
        f"{f.relative_to(PKG.parent)}:{line} imports {name}"
        for f in files for line, name in _imports(f)
        if any(name == up or name.startswith(up + ".") for up in UPWARD)
    ]
    assert bad == []


def test_selection_runs_stages_by_name_and_imports_nothing_above_it():
    above = ("texprep.report", "texprep.stages", "texprep.cli", "texprep.batch", "texprep.unwrap_job")
    bad = [f"select.py:{line} imports {name}" for line, name in _imports(PKG / "select.py")
           if any(name == up or name.startswith(up + ".") for up in above)]
    assert bad == []


def test_the_import_walk_sees_lazy_and_relative_imports(tmp_path):
    # the checker itself: an import inside a function and a relative one both count
    probe = tmp_path / "texprep" / "geometry" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text("def f():\n    from texprep.report.best import lookup\n\nfrom ..select import auto_layout\n")
    names = [n for _, n in _imports(probe, tmp_path)]
    assert "texprep.report.best" in names and "texprep.select" in names


def test_no_stage_is_a_lambda_and_the_side_road_is_gone():
    assert not (PKG / "pipeline.py").exists() and not (PKG / "ingest" / "stage.py").exists()
    from texprep import registry

    for name in registry.names():
        fn = registry.get(name).fn
        assert fn.__name__ != "<lambda>" and "<locals>" not in fn.__qualname__, name
    for path in PKG.rglob("*.py"):  # nothing builds a Stage around a lambda
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == "Stage":
                assert not any(isinstance(a, ast.Lambda) for a in [*node.args, *(k.value for k in node.keywords)]), path


def test_run_settings_and_tangents_are_not_uv_options():
    from dataclasses import fields

    from texprep.uv_options import OPTIONS

    names = {f.name for cls in OPTIONS.values() for f in fields(cls)}
    assert "tile_size" in names and not names & {"isolate", "timeout", "label", "tangents"}


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "texprep", *map(str, args)], capture_output=True, text=True,
                          timeout=TIMEOUT, cwd=cwd)


def test_a_cli_command_and_its_recipe_give_the_same_bytes(data_dir, tmp_path):
    model = data_dir / "models" / "suzanne.obj"
    cli_out = tmp_path / "cli" / "suzanne.glb"
    cli_out.parent.mkdir()
    res = _run("unwrap", model, "--method", "box", "-o", cli_out, "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["stages"] == ["load", "uv.box", "tangents", "export.glb"]
    recipe = tmp_path / "box.toml"
    recipe.write_text(
        f'template = "{{model}}.glb"\n[inputs]\nmodel = ["{model}"]\n[matrix]\nmethod = ["box"]\n'
        '[[stage]]\nuse = "load"\n[[stage]]\nuse = "uv.{method}"\n[[stage]]\nuse = "tangents"\n'
        '[[stage]]\nuse = "export.glb"\n'
    )
    res = _run("run", recipe, "-o", tmp_path / "recipe", "--workers", "1")
    assert res.returncode == 0, res.stderr
    recipe_glb = tmp_path / "recipe" / "suzanne.glb"
    assert recipe_glb.read_bytes() == cli_out.read_bytes()  # the whole file, ownership stamp included
    from texprep.ownership import glb_record

    record, intact = glb_record(cli_out)
    assert intact and record["command"] == "export.glb"
    # and the stamp still lets unwrap replace its own earlier output without --overwrite
    res = _run("unwrap", model, "--method", "spherical", "-o", cli_out)
    assert res.returncode == 0, res.stderr
    assert cli_out.read_bytes() != recipe_glb.read_bytes()


def _digests(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in ("timings.json", ".texprep-output.json")}


def test_the_same_inputs_give_byte_identical_report_files(data_dir, tmp_path):
    from texprep.report import run_report

    model = data_dir / "models" / "suzanne.obj"
    a = run_report([model], tmp_path / "a", "box,spherical")
    b = run_report([model], tmp_path / "b", "box,spherical")
    da, db = _digests(tmp_path / "a"), _digests(tmp_path / "b")
    assert {"report.json", "report.md", "report.html"} <= set(da) and any(k.startswith("images/") for k in da)
    assert da == db
    timings = json.loads((tmp_path / "a" / "timings.json").read_text())
    assert timings["created"] and set(timings["cells"]["suzanne"]) == {"box", "spherical"}
    assert all(v >= 0 for v in timings["cells"]["suzanne"].values())
    doc = json.loads((tmp_path / "a" / "report.json").read_text())
    assert "created" not in doc and all("seconds" not in c for r in doc["models"] for c in r["cells"])
    assert a["timings"]["cells"].keys() == b["timings"]["cells"].keys()


@pytest.mark.parametrize(
    "module, call, library",
    [
        ("texprep.uv_options", lambda m: m.uv_options("box", caps=True), "caps apply to the cylindrical method only"),
        ("texprep.uv_options", lambda m: m.uv_options("spherical", tile_size=-1), "tile_size must be a positive number"),
        ("texprep.ingest.pack", lambda m: m.parse_res("3q"), "res must look like 1k"),
        ("texprep.ingest.budget", lambda m: m.parse_size("lots", 1), "max_memory must look like"),
        ("texprep.report.run", lambda m: m.parse_methods(","), "methods is empty"),
    ],
)
def test_library_errors_name_parameters_not_flags(module, call, library):
    import importlib

    with pytest.raises(InputError) as err:
        call(importlib.import_module(module))
    assert library in err.value.message and " --" not in f" {err.value.message}"


def test_the_cli_maps_parameters_to_its_flags(data_dir, tmp_path):
    model = data_dir / "models" / "suzanne.obj"
    cases = [
        (("unwrap", model, "--method", "box", "--caps", "-o", tmp_path / "a.glb"),
         "--caps apply to --method cylindrical only"),
        (("unwrap", model, "--method", "box", "--repeat", "3", "-o", tmp_path / "a.glb"),
         "--repeat applies to --method spherical or cylindrical only"),
        (("unwrap", model, "--tile-size", "-1", "-o", tmp_path / "a.glb"), "--tile-size must be a positive number"),
        (("unwrap", model, "--uv-space", "atlas", "-o", tmp_path / "a.glb"), "--uv-space 'atlas' needs a chart method"),
        (("report", model, "--methods", ",", "-o", tmp_path / "r"), "--methods is empty"),
        (("ingest", data_dir / "textures" / "metal_plate", "-o", tmp_path / "i", "--res", "3q"), "--res must look like 1k"),
        (("ingest", data_dir / "textures" / "metal_plate", "-o", tmp_path / "i", "--tile-size-m", "0"), "--tile-size-m must be a positive number"),
    ]
    for args, text in cases:
        res = _run(*args)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and text in lines[0], (args, res.stderr)
    assert not (tmp_path / "a.glb").exists() and not (tmp_path / "r").exists() and not (tmp_path / "i").exists()


def test_unwrap_output_names_are_not_templates(data_dir, tmp_path):
    out = tmp_path / "odd {model} name}.glb"  # braces in a file name: written as given
    res = _run("unwrap", data_dir / "models" / "suzanne.obj", "--method", "box", "-o", out)
    assert res.returncode == 0, res.stderr
    assert out.is_file() and sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_unwrap_no_tangents_leaves_the_stage_out(data_dir, tmp_path):
    from texprep.gltf import read_glb
    from texprep.unwrap_job import unwrap_stages
    from texprep.uv_options import uv_options

    names = [s.name for s in unwrap_stages("m.obj", "m.glb", uv_options("box"), tangents=False)]
    assert names == ["load", "uv.box", "export.glb"]
    out = tmp_path / "n.glb"
    res = _run("unwrap", data_dir / "models" / "suzanne.obj", "--method", "box", "--no-tangents", "-o", out)
    assert res.returncode == 0, res.stderr
    assert read_glb(out).tangents is None


@pytest.mark.slow
def test_demo_shows_the_report_with_figures(tmp_path):
    from texprep.demo import run_demo

    summary = run_demo(tmp_path / "d", methods=("box", "spherical"), models=("capsule",))
    html = Path(summary["report"]["html"]).read_text("utf-8")
    images = sorted((tmp_path / "d" / "report" / "images").glob("*.png"))
    assert len(images) >= 2 and html.count("data:image/png;base64,") >= len(images)  # the figures, inline
    report = json.loads(Path(summary["report"]["json"]).read_text())
    assert report["methods"] == ["box", "spherical"] and report["summary"]["ok"] == 2
    # the table's numbers and the report's come from the same measurement of the same UVs
    row = next(r for r in summary["results"] if r["method"] == "box")
    cell = next(c for c in report["models"][0]["cells"] if c["method"] == "box")
    assert row["l2_stretch"] == pytest.approx(cell["metrics"]["l2_stretch"], rel=1e-6)


@pytest.mark.slow
def test_demo_without_matplotlib_still_writes_its_report(tmp_path):
    # matplotlib is the report extra: a plain install's demo gives the report without figures
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from texprep.demo import run_demo\n"
            "s = run_demo(sys.argv[1], methods=('box',), models=('capsule',))\n"
            "print(s['notes'][0])\n")
    res = subprocess.run([sys.executable, "-c", code, str(tmp_path / "d")], capture_output=True, text=True,
                         timeout=TIMEOUT)
    assert res.returncode == 0, res.stderr
    assert "texprep[report]" in res.stdout
    assert (tmp_path / "d" / "report" / "report.html").is_file() and not (tmp_path / "d" / "report" / "images").exists()
