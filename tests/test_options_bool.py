"""``true`` is not a number: every numeric stage option refuses a bool, on every road that builds one.

Python's bool is an int (True == 1), so a check such as ``1 <= value <= 100`` or ``value in
(0, 1)`` lets ``True`` through. The scan covers every registered stage (and the nested option
structs), so a stage added later is checked too.
"""

from __future__ import annotations

import dataclasses
import types
import typing

import pytest

from texprep import registry
from texprep.errors import InputError
from texprep.recipe import load_recipe
from texprep.stages.material import SAMPLES


def _numeric(hint) -> bool:
    args = typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, types.UnionType) else (hint,)
    return any(a in (int, float) for a in args) and bool not in args


def _numeric_tuple(hint) -> int:
    """The length of a fixed tuple of numbers in ``hint`` (center: tuple[float, float, float]), else 0."""
    for arg in (typing.get_args(hint) if typing.get_origin(hint) is not tuple else ()) + (hint,):
        if typing.get_origin(arg) is tuple:
            inner = typing.get_args(arg)
            if inner and Ellipsis not in inner and all(a in (int, float) for a in inner):
                return len(inner)
    return 0


def _cases():
    for name in registry.names():
        if name.startswith("test."):  # the batch tests' own helper stages, when loaded
            continue
        options = registry.get(name).options
        hints = typing.get_type_hints(options)
        for f in dataclasses.fields(options):
            if _numeric(hints[f.name]):
                yield pytest.param(name, f.name, True, id=f"{name}.{f.name}=true")
                yield pytest.param(name, f.name, False, id=f"{name}.{f.name}=false")
            elif n := _numeric_tuple(hints[f.name]):
                yield pytest.param(name, f.name, (True,) * n, id=f"{name}.{f.name}=[true...]")


CASES = list(_cases())
BASE = {"material.ingest": {"sample": SAMPLES[0]}}  # what a stage needs besides the option tested


def test_the_scan_sees_the_options_the_issue_names():
    ids = {c.id for c in CASES}
    assert {"uv.box.tile_size=true", "render.size=true", "uv.box.uv_set=true", "textures.quality=true",
            "displace.scale=true", "uv.spherical.center=[true...]"} <= ids


@pytest.mark.parametrize(("stage", "option", "value"), CASES)
def test_registry_make_refuses_a_bool_for_a_number(stage, option, value):
    with pytest.raises(InputError, match=option):
        registry.make(stage, **BASE.get(stage, {}), **{option: value})


@pytest.mark.parametrize(("stage", "option", "value"), CASES)
def test_options_built_directly_refuse_a_bool_for_a_number(stage, option, value):
    # the Python API road: options constructed without the registry's coercion
    with pytest.raises(InputError, match=option):
        registry.get(stage).options(**BASE.get(stage, {}), **{option: value})


def test_coerce_keeps_bool_apart_from_int_literals():
    hint = typing.Literal[0, 1]
    assert registry.coerce(1, hint) == 1
    with pytest.raises(ValueError, match="got True"):
        registry.coerce(True, hint)
    assert registry.coerce(True, typing.Literal[True, "auto"]) is True


@pytest.mark.parametrize("value", ["true", "false"])
def test_a_recipe_refuses_true_for_a_number_through_set_and_the_matrix(tmp_path, value):
    recipe = tmp_path / "r.toml"
    recipe.write_text(
        'template = "{model}_{t}.glb"\n[inputs]\nsample = ["torus"]\n[matrix]\nt = [VALUE]\n'
        '[[stage]]\nuse = "load"\n[[stage]]\nuse = "uv.box"\ntile_size = "{t}"\n'
        '[[stage]]\nuse = "render"\nsize = 64\n[[stage]]\nuse = "export.glb"\n'.replace("VALUE", value)
    )
    with pytest.raises(InputError, match="tile_size"):
        load_recipe(recipe, out_dir=tmp_path / "out")
    with pytest.raises(InputError, match="size"):
        load_recipe(recipe, ["matrix.t=[0.5]", f"stage.3.size={value}"], out_dir=tmp_path / "out")
    with pytest.raises(InputError, match="uv_set"):
        load_recipe(recipe, ["matrix.t=[0.5]", f"stage.2.uv_set={value}"], out_dir=tmp_path / "out")
