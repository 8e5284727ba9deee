"""`texprep run` never loses a user's file: every output a cell or a batch step writes is
checked before anything runs (a user's file, a symlink, an input, a foreign cache folder)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from texprep.cli import app

runner = CliRunner()
FOREIGN = "exists and was not written by texprep; pass --overwrite"


def _recipe(tmp_path: Path, *, stages: str = "", methods=("box", "spherical"), extra: str = "") -> Path:
    text = f"""name = "r"
template = "{{model}}_{{method}}.glb"
{extra}
[inputs]
sample = ["capsule"]
[matrix]
method = {json.dumps(list(methods))}
[[stage]]
use = "load"
[[stage]]
use = "uv.{{method}}"
tile_size = 0.5
[[stage]]
use = "metrics"
file = "{{model}}_{{method}}.metrics.json"
{stages}
[[stage]]
use = "export.glb"
"""
    path = tmp_path / "r.toml"
    path.write_text(text)
    return path


def _run(*args: str):
    return runner.invoke(app, ["run", *map(str, args), "--workers", "1"])


def _cells(out: Path) -> dict[str, dict]:
    return {c["id"]: c for c in json.loads((out / "run.json").read_text())["cells"]}


def test_a_users_files_at_a_cells_outputs_survive_that_cell_fails_the_others_complete(tmp_path):
    recipe, out = _recipe(tmp_path), tmp_path / "out"
    out.mkdir()
    glb, js = out / "capsule_box.glb", out / "capsule_box.metrics.json"
    glb.write_bytes(b"glTF my own model")
    js.write_text('{"mine": 1}')
    for _ in range(2):  # a fresh -o and a resumed one alike
        res = _run(recipe, "-o", out)
        assert res.exit_code == 4, res.output
        assert glb.read_bytes() == b"glTF my own model" and js.read_text() == '{"mine": 1}'
        cells = _cells(out)
        assert cells["capsule__box"]["status"] == "failed"
        assert cells["capsule__box"]["error"] == f"{js}: {FOREIGN}"
        assert cells["capsule__spherical"]["status"] in ("ok", "skipped")
        assert (out / "capsule_spherical.glb").is_file()
    res = _run(recipe, "-o", out, "--overwrite")
    assert res.exit_code == 0, res.output
    assert glb.read_bytes()[:4] == b"glTF" and glb.read_bytes() != b"glTF my own model"
    assert json.loads(js.read_text())["metrics"]["l2_stretch"] >= 1.0


def test_texprep_s_own_outputs_are_replaced_but_not_once_edited(tmp_path):
    recipe, out = _recipe(tmp_path, methods=("box",)), tmp_path / "out"
    assert _run(recipe, "-o", out).exit_code == 0
    js = out / "capsule_box.metrics.json"
    assert _run(recipe, "-o", out, "--no-resume").exit_code == 0  # ours (run.json proves it): replaced
    js.write_text(js.read_text() + " ")
    res = _run(recipe, "-o", out, "--no-resume")
    assert res.exit_code == 4
    assert _cells(out)["capsule__box"]["error"] == f"{js}: was changed since texprep wrote it; pass --overwrite"
    assert js.read_text().endswith(" ")


def test_what_a_failed_cell_wrote_is_its_own_on_the_next_run(tmp_path):
    # the metrics file is written, then ingesting a pack fails (it holds no maps yet); with the
    # pack fixed, the rerun replaces the metrics file it wrote without --overwrite
    from texprep.samples.packs import write_sample_pack

    pack, out = tmp_path / "pack", tmp_path / "out"
    pack.mkdir()
    recipe = _recipe(tmp_path, methods=("box",), stages=f'[[stage]]\nuse = "material.ingest"\npack = "{pack}"\n')
    res = _run(recipe, "-o", out)
    assert res.exit_code == 4, res.output
    assert (out / "capsule_box.metrics.json").is_file()
    assert _cells(out)["capsule__box"]["written"][0]["path"] == "capsule_box.metrics.json"
    write_sample_pack(pack, size=32, name="tiles")
    res = _run(recipe, "-o", out)
    assert res.exit_code == 0, _cells(out)


@pytest.mark.parametrize("kind", ["outside", "dangling", "folder"])
def test_symlinks_at_output_paths_are_refused_naming_the_link_even_with_overwrite(tmp_path, kind):
    recipe, out = _recipe(tmp_path, methods=("box",)), tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.json"
    victim.write_text("precious")
    if kind == "outside":
        link = out / "capsule_box.metrics.json"
        link.symlink_to(victim)
    elif kind == "dangling":
        link = out / "capsule_box.glb"
        link.symlink_to(tmp_path / "nowhere.glb")
    else:  # a folder of the output path is a link to a user's folder
        (tmp_path / "mine").mkdir()
        link = out / "m"
        link.symlink_to(tmp_path / "mine", target_is_directory=True)
        recipe.write_text(recipe.read_text().replace('file = "{model}', 'file = "m/{model}'))
    for flags in ((), ("--overwrite",)):
        res = _run(recipe, "-o", out, *flags)
        assert res.exit_code == 4
        error = _cells(out)["capsule__box"]["error"]
        assert error.startswith(f"{os.path.abspath(link)}: is a symlink"), error
    assert os.path.islink(link) and victim.read_text() == "precious"
    assert not (tmp_path / "nowhere.glb").exists() and not list((tmp_path / "mine").iterdir() if kind == "folder" else [])


def test_an_output_over_an_input_is_refused_before_anything_is_written(tmp_path, data_dir):
    inp = tmp_path / "inp"
    inp.mkdir()
    model = inp / "box.glb"
    model.write_bytes((data_dir / "gltf-reference" / "BoxTextured.glb").read_bytes())
    before = model.read_bytes()
    recipe = tmp_path / "r2.toml"
    recipe.write_text(f'[inputs]\nmodel = ["{model}"]\n[matrix]\nmethod = ["box"]\n'
                      '[[stage]]\nuse = "load"\n[[stage]]\nuse = "uv.{method}"\n[[stage]]\nuse = "export.glb"\n')
    for flags in ((), ("--overwrite",)):
        res = _run(recipe, "-o", inp, "--set", 'template="{model}.glb"', *flags)
        assert res.exit_code == 2, res.output
        assert "is an input of the run" in res.output
    assert model.read_bytes() == before and sorted(p.name for p in inp.iterdir()) == ["box.glb"]


def test_a_file_template_into_an_input_folder_is_refused(tmp_path):
    from texprep.samples.packs import write_sample_pack

    pack = write_sample_pack(tmp_path / "pack", size=32, name="tiles")
    before = sorted(p.name for p in pack.iterdir())
    recipe = _recipe(tmp_path, methods=("box",), stages='[[stage]]\nuse = "material.ingest"\n'
                     f'pack = "{pack}"\n')
    recipe.write_text(recipe.read_text().replace('file = "{model}', 'file = "pack/{model}'))
    res = _run(recipe, "-o", tmp_path)
    assert res.exit_code == 2 and "inside" in res.output and "an input of the run" in res.output, res.output
    res = _run(recipe, "-o", pack / "out")  # the output folder itself inside the pack
    assert res.exit_code == 2, res.output
    assert sorted(p.name for p in pack.iterdir()) == before


def test_a_cache_folder_of_the_users_is_refused_a_new_one_is_marked(tmp_path):
    recipe, out = _recipe(tmp_path, methods=("box",)), tmp_path / "out"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "hashes.json").write_text("my notes")
    res = _run(recipe, "-o", out, "--set", f'settings.cache_dir="{mine}"')
    assert res.exit_code == 2 and "is not a texprep cache folder" in res.output
    assert (mine / "hashes.json").read_text() == "my notes" and not (out / "run.json").exists()
    fresh = tmp_path / "cache"
    for _ in range(2):
        assert _run(recipe, "-o", out, "--set", f'settings.cache_dir="{fresh}"').exit_code == 0
    assert (fresh / ".texprep-cache.json").is_file()


def test_run_json_that_is_a_symlink_is_refused(tmp_path):
    recipe, out = _recipe(tmp_path, methods=("box",)), tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "notes.txt"
    victim.write_text("mine")
    (out / "run.json").symlink_to(victim)
    res = _run(recipe, "-o", out, "--overwrite")
    assert res.exit_code == 2 and "run.json: the run record is a symlink" in res.output
    assert victim.read_text() == "mine"


def test_the_python_api_road_is_as_safe(tmp_path):
    from texprep import registry
    from texprep.context import RunContext
    from texprep.errors import InputError

    user = tmp_path / "capsule_box.glb"
    user.write_bytes(b"mine")
    stages = [registry.make("load", sample="capsule"), registry.make("uv.box"), registry.make("export.glb")]
    ctx = RunContext(out_dir=tmp_path).with_values(model="capsule", method="box")
    with pytest.raises(InputError, match="exists and was not written by texprep"):
        registry.run(stages, ctx=ctx)
    assert user.read_bytes() == b"mine"


RENDER = """[[stage]]
use = "render"
views = ["front"]
modes = ["checker"]
size = 32
metrics = false
file = "frames/{model}_{method}_{{view}}_{{mode}}.png"
sheets = "sheets"
"""


@pytest.mark.slow
def test_a_users_png_at_a_frame_path_survives(tmp_path):
    recipe, out = _recipe(tmp_path, stages=RENDER), tmp_path / "out"
    frame = out / "frames" / "capsule_box_front_checker.png"
    frame.parent.mkdir(parents=True)
    frame.write_bytes(b"my picture")
    res = _run(recipe, "-o", out)
    assert res.exit_code == 4, res.output
    assert _cells(out)["capsule__box"]["error"] == f"{frame}: {FOREIGN}"
    assert frame.read_bytes() == b"my picture"
    assert (out / "frames" / "capsule_spherical_front_checker.png").is_file()
    assert (out / "sheets" / "capsule_checker.png").is_file()  # the batch step still runs


@pytest.mark.slow
def test_a_users_file_in_a_batch_output_folder_is_found_before_the_first_cell(tmp_path):
    recipe, out = _recipe(tmp_path, stages=RENDER), tmp_path / "out"
    (out / "sheets").mkdir(parents=True)
    (out / "sheets" / "notes.txt").write_text("mine")
    res = _run(recipe, "-o", out)
    assert res.exit_code == 2 and "notes.txt" in res.output, res.output
    assert sorted(p.name for p in out.iterdir()) == ["sheets"]  # no cell ran, no run.json
    assert (out / "sheets" / "notes.txt").read_text() == "mine"


@pytest.mark.slow
def test_run_json_is_never_left_running_after_an_exit(tmp_path):
    # a user's file lands in sheets/ while the cells run: the batch step refuses at the end,
    # and run.json says how the run ended
    from texprep.batch import run_batch
    from texprep.errors import InputError
    from texprep.recipe import load_recipe

    recipe, out = _recipe(tmp_path, stages=RENDER), tmp_path / "out"
    plan = load_recipe(recipe, out_dir=out)

    def progress(done, total, record):
        (out / "sheets").mkdir(exist_ok=True)
        (out / "sheets" / "notes.txt").write_text("mine")

    with pytest.raises(InputError, match="notes.txt"):
        run_batch(plan, workers=1, progress=progress)
    doc = json.loads((out / "run.json").read_text())
    assert doc["run"]["state"] == "failed" and "notes.txt" in doc["run"]["error"]
    assert (out / "sheets" / "notes.txt").read_text() == "mine"
