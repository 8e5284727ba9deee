"""Recipe loading: the plan's cells, overrides, and every mistake caught at load time in one line."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import pytest

from texprep.errors import InputError
from texprep.recipe import apply_override, expand_env, load_recipe, parse_value

REPO = Path(__file__).resolve().parents[1]
PIPELINES = sorted((REPO / "pipelines").glob("*.toml"))

CUBE_OBJ = """v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8
"""

BASE = """
name = "t"
output = "out"
[inputs]
model = "models/*.obj"
[matrix]
method = ["box", "spherical"]
[[stage]]
use = "load"
[[stage]]
use = "uv.{method}"
tile_size = 0.5
[[stage]]
use = "tangents"
[[stage]]
use = "export.glb"
"""


@pytest.fixture
def recipe(tmp_path):
    (tmp_path / "models").mkdir()
    for name in ("a", "b"):
        (tmp_path / "models" / f"{name}.obj").write_text(CUBE_OBJ)

    def write(text=BASE, name="r.toml"):
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


def _error(path, *overrides, out_dir=None):
    with pytest.raises(InputError) as exc:
        load_recipe(path, list(overrides), out_dir=out_dir)
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_plan_has_one_cell_per_model_and_method(recipe, tmp_path):
    plan = load_recipe(recipe())
    assert [c.id for c in plan.cells] == ["a__box", "a__spherical", "b__box", "b__spherical"]
    cell = plan.cells[1]
    assert dict(cell.values) == {"model": "a", "method": "spherical"}
    assert cell.inputs == {"model": (tmp_path / "models" / "a.obj").resolve()}
    assert [s.name for s in cell.stages] == ["load", "uv.spherical", "tangents", "export.glb"]
    assert cell.stages[1].options.tile_size == 0.5
    assert cell.outputs == (Path("out") / "a_spherical.glb",)
    assert plan.out_dir == Path("out") and plan.ctx.out_dir == Path("out")
    assert pickle.loads(pickle.dumps(cell.stages)) == cell.stages


def test_inputs_are_relative_to_the_recipe_not_the_current_folder(recipe, tmp_path, monkeypatch):
    path = recipe()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    plan = load_recipe(Path("..") / path.name)
    assert len(plan.cells) == 4 and plan.cells[0].inputs["model"] == (tmp_path / "models" / "a.obj").resolve()


def test_set_overrides_any_value_and_o_the_output(recipe, tmp_path):
    plan = load_recipe(recipe(), ['matrix.method=["box"]', "stage.2.tile_size=2", "template={model}-{method}.glb"],
                       out_dir=tmp_path / "o")
    assert [c.id for c in plan.cells] == ["a__box", "b__box"]
    assert plan.cells[0].stages[1].options.tile_size == 2.0
    assert plan.cells[0].outputs == (tmp_path / "o" / "a-box.glb",)
    plan = load_recipe(recipe(), [f'inputs.model="{tmp_path}/models/b.obj"'])
    assert [c.id for c in plan.cells] == ["b__box", "b__spherical"]


def test_override_values_parse_as_toml_or_stay_strings():
    assert parse_value('["box", "xatlas"]') == ["box", "xatlas"]
    assert parse_value("0.5") == 0.5 and parse_value("true") is True
    assert parse_value("out/dir") == "out/dir"
    doc = {"stage": [{"use": "load"}]}
    apply_override(doc, "stage.1.sample=bust")
    assert doc["stage"][0]["sample"] == "bust"
    for bad, message in [("stage.3.x=1", "stage 3 does not exist"), ("nope=1", "unknown recipe key"),
                         ("matrix", "KEY=VALUE"), ("stage.1=1", "name a stage option")]:
        with pytest.raises(InputError, match=message):
            apply_override({"stage": [{"use": "load"}]}, bad)


def test_environment_variables_expand_with_defaults(recipe, tmp_path, monkeypatch):
    monkeypatch.setenv("H6_MODELS", str(tmp_path / "models"))
    plan = load_recipe(recipe(), ['inputs.model="${H6_MODELS}/a.obj"'])
    assert [c.id for c in plan.cells] == ["a__box", "a__spherical"]
    monkeypatch.delenv("H6_MODELS")
    plan = load_recipe(recipe(), ['inputs.model="${H6_MODELS:-models}/b.obj"'])
    assert [c.id for c in plan.cells] == ["b__box", "b__spherical"]
    assert "environment variable H6_MODELS is not set" in _error(recipe(), 'inputs.model="$H6_MODELS/a.obj"')
    assert expand_env("x/${HOME}", "w") == f"x/{os.environ['HOME']}"


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ('stage.2.use="uv.boxx"', "stage 2 (uv.boxx): unknown stage 'uv.boxx' (did you mean 'uv.box'?)"),
        ("stage.2.tile_sise=1", "unknown option 'tile_sise' (did you mean 'tile_size'?)"),
        ('stage.2.tile_size="big"', "option 'tile_size': expected a number, got 'big'"),
        ("stage.2.tile_size=-1", "tile_size must be a positive number, got -1"),
        ('stage.1.path="nope.obj"', "stage 1 (load): option 'path': model not found"),
        ('inputs.model="models/*.stl"', "matches no model file"),
        ('inputs.model="models/c.obj"', "model not found"),
        ('inputs.pack="packs/wood"', "texture pack not found"),
        ('inputs.pack="packs/*/"', "matches no pack folder or .zip"),
        ("template={model}.glb", "would both write"),
        ('inputs.model="models"', "is a folder; give model files or a glob"),
        ('inputs.pack="models/a.obj"', "is neither a pack folder nor a .zip file"),
        ('stage.2.use="uv.{methd}"', "uses {methd}, which is not a matrix key (have: model, method) (did you mean 'method'?)"),
        ('matrix.method=["box", "planar"]', "stage 2 (uv.{method} = uv.planar): unknown stage 'uv.planar'"),
        ("settings.timout=3", "unknown setting 'timout' (did you mean 'timeout'?)"),
        ('inputs.models="x"', "unknown input kind 'models' (did you mean 'model'?)"),
        ("template={model}_{method}.png", "must end in .glb"),
        ("template={model}_{stage}.glb", "uses {stage}, which this run does not define"),
    ],
)
def test_mistakes_fail_at_load_with_one_line_naming_file_stage_and_option(recipe, override, expected):
    path = recipe()
    text = _error(path, override)
    assert text.startswith(f"{path}: ") and expected in text


def test_unknown_top_level_key_and_bad_toml(recipe):
    path = recipe(BASE.replace('output = "out"', 'ouput = "out"'))
    assert "unknown recipe key 'ouput' (did you mean 'output'?)" in _error(path)
    path = recipe("[[stage]\nuse = 1")
    assert "not valid TOML" in _error(path)
    assert "recipe not found" in _error(path.with_name("missing.toml"))
    assert "needs [[stage]] tables" in _error(recipe('name = "x"'))


def test_two_models_with_one_name_are_refused(recipe, tmp_path):
    (tmp_path / "models" / "sub").mkdir()
    (tmp_path / "models" / "sub" / "a.obj").write_text(CUBE_OBJ)
    text = _error(recipe(), 'inputs.model=["models/*.obj", "models/sub/*.obj"]')
    assert "are both named 'a'" in text


def test_output_that_is_a_file_is_refused(recipe, tmp_path):
    (tmp_path / "file").write_text("x")
    assert "output must be a folder, not a file" in _error(recipe(), out_dir=tmp_path / "file")


def test_typed_matrix_values_substitute_whole(recipe):
    text = BASE.replace('tile_size = 0.5', 'tile_size = "{tile}"').replace(
        'method = ["box", "spherical"]', 'method = ["box"]\ntile = [0.5, 2]')
    plan = load_recipe(recipe(text), ["template={model}_{method}_{tile}.glb"])
    assert [c.stages[1].options.tile_size for c in plan.cells] == [0.5, 2.0, 0.5, 2.0]
    assert plan.cells[1].id == "a__box__2" and plan.cells[1].outputs[0].name == "a_box_2.glb"


def test_sample_inputs_and_a_sample_pack_need_no_files(tmp_path):
    plan = load_recipe(REPO / "pipelines" / "demo.toml", out_dir=tmp_path / "d")
    assert len(plan.cells) == 12 and plan.cells[0].inputs == {}
    stages = plan.cells[0].stages
    assert stages[0].options.sample == "bust" and stages[1].options.sample == "tiles"
    assert plan.cells[0].outputs[:2] == (tmp_path / "d" / "metrics" / "bust_spherical.json",
                                         tmp_path / "d" / "glb" / "bust_spherical.glb")
    assert tmp_path / "d" / "renders" / "bust_spherical_front_checker.png" in plan.cells[0].outputs


@pytest.mark.parametrize("path", PIPELINES, ids=[p.stem for p in PIPELINES])
def test_every_shipped_recipe_loads_on_the_real_data(path, data_dir, monkeypatch, tmp_path):
    monkeypatch.setenv("TEXPREP_DATA", str(data_dir))
    # the demo's later recipes read a glb the demo wrote (texprep.demo.STEPS): here a shared one
    sets = [f'inputs.model="{data_dir / "gltf-reference" / "DamagedHelmet.glb"}"'] if path.stem in (
        "demo-transfer", "demo-web") else []
    plan = load_recipe(path, sets, out_dir=tmp_path / "out")
    assert plan.cells and not (tmp_path / "out").exists()
    for cell in plan.cells:
        for p in cell.inputs.values():
            assert p.exists() and data_dir in p.parents


def test_pipelines_folder_has_the_three_recipes():
    assert {"demo", "models", "packs"} <= {p.stem for p in PIPELINES}


def test_settings_reach_the_run_context(recipe, tmp_path):
    plan = load_recipe(recipe(), ["settings.isolate=false", "settings.timeout=30"], out_dir=tmp_path / "o")
    assert plan.ctx.isolate is False and plan.ctx.timeout == 30.0
    assert plan.ctx.cache_dir == tmp_path / "o" / ".texprep-cache"
    assert "timeout must be a positive number" in _error(recipe(), "settings.timeout=-1")
    assert "settings.isolate: expected true or false" in _error(recipe(), 'settings.isolate="no"')
