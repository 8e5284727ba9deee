"""Output names from templates are checked when the plan is made: too long or malformed is one line.

A name over the file system's NAME_MAX used to fail at write time (internal: OSError, errno 36),
after the cell's other outputs had been written.
"""

from __future__ import annotations

import os

import pytest
from typer.testing import CliRunner

from texprep.cli import app
from texprep.context import RunContext, name_max
from texprep.errors import InputError
from texprep.recipe import load_recipe

RECIPE = """
template = "{model}_{method}.glb"
[inputs]
sample = ["torus"]
[matrix]
method = ["box"]
[[stage]]
use = "load"
[[stage]]
use = "uv.{method}"
[[stage]]
use = "metrics"
file = "{model}_{method}.metrics.json"
[[stage]]
use = "export.glb"
"""


def test_name_max_is_the_file_systems(tmp_path):
    assert name_max(tmp_path) == os.pathconf(tmp_path, "PC_NAME_MAX")
    assert name_max(tmp_path / "not" / "yet") == name_max(tmp_path)  # the nearest existing parent


def test_a_name_at_the_limit_passes_and_one_byte_more_is_refused(tmp_path):
    ctx = RunContext(out_dir=tmp_path, values={"model": "m"})
    limit = name_max(tmp_path)
    ok = ctx.output_path(f"{{model:>{limit - 4}}}.glb")  # exactly `limit` bytes with ".glb"
    assert len(ok.name) == limit
    with pytest.raises(InputError, match=f"gives a file name of {limit + 1} bytes; the file system allows {limit}"):
        ctx.output_path(f"{{model:>{limit - 3}}}.glb")
    with pytest.raises(InputError, match="gives a file name of 300 bytes"):
        ctx.output_path("frames/" + "x" * 300)  # every part of the name is checked


def test_a_bad_format_spec_is_one_line_not_internal(tmp_path):
    with pytest.raises(InputError, match=r"output name template '\{model:d\}.glb': Unknown format code"):
        RunContext(out_dir=tmp_path, values={"model": "m"}).output_path("{model:d}.glb")


@pytest.mark.parametrize("override", ['template="{model:>300}.glb"', 'stage.3.file="{model}_' + 'x' * 300 + '.json"'])
def test_the_recipe_refuses_a_long_name_before_any_cell_runs(tmp_path, override):
    recipe = tmp_path / "r.toml"
    recipe.write_text(RECIPE)
    with pytest.raises(InputError, match="gives a file name of 3[0-9][0-9] bytes"):
        load_recipe(recipe, [override], out_dir=tmp_path / "out")
    res = CliRunner().invoke(app, ["run", str(recipe), "-o", str(tmp_path / "out"), "--set", override])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "file system allows" in lines[0] and str(recipe) in lines[0]
    assert not (tmp_path / "out").exists()
