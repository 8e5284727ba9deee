"""The `render` stage in a stage list, and contact sheets with a failed cell marked."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from texprep import registry
from texprep.context import RunContext
from texprep.errors import InputError
from texprep.render.sheet import contact_sheet


def test_render_stage_writes_the_planned_pngs_and_screen_metrics(tmp_path):
    stage = registry.make("render", views=["front", "top"], modes=["checker", "normals"], size=64)
    ctx = RunContext(out_dir=tmp_path, values={"model": "torus", "method": "box"}, cache_dir=tmp_path / "cache")
    planned = stage.outputs(ctx)
    assert len(planned) == 4
    stages = [registry.make("load", sample="torus"), registry.make("uv.box"), registry.make("tangents"), stage]
    asset = registry.run(stages, None, ctx)
    for p in planned:
        img = np.asarray(Image.open(p))
        assert img.shape == (64, 64, 3) and img.std() > 5
    assert set(asset.metrics.screen) == {"front", "top"}
    for figures in asset.metrics.screen.values():
        assert figures["pixels"] > 300 and figures["l2_stretch"] >= 1.0 and figures["angle"]["mean"] >= 1.0


@pytest.mark.parametrize("opts, words", [({"views": ["sideways"]}, "unknown view"), ({"modes": ["glossy"]}, "unknown mode"),
                                         ({"size": 0}, "size must"), ({"file": "x.jpg"}, "must end in .png"),
                                         ({"sheets": "../up"}, "sheets must be a folder"),
                                         ({"sheets": "s", "sheet": "a.png"}, "not with sheet")])
def test_bad_options_fail_when_made(opts, words):
    with pytest.raises(InputError, match=words):
        registry.make("render", **opts)


def test_contact_sheet_marks_a_failed_cell_and_keeps_the_rest():
    tile = 40
    good = np.full((tile, tile, 3), 200, np.uint8)
    cells = {("box", "front"): good, ("box", "top"): good, ("xatlas", "front"): "xatlas crashed", ("xatlas", "top"): good}
    sheet = contact_sheet(cells, ["box", "xatlas"], ["front", "top"], tile, "torus - pbr")
    h, w = sheet.shape[:2]
    assert (w, h) == (90 + 2 * tile, 36 + 2 * tile)
    failed = sheet[36 + tile:36 + 2 * tile, 90:90 + tile]
    assert (failed[..., 0].astype(int) - failed[..., 1] > 100).any()  # the red cross
    assert (sheet[36:36 + tile, 90:90 + tile] == 200).all()  # a good cell as given


def test_render_stage_sheet_marks_a_failed_frame_and_completes(tmp_path):
    # a model without UVs: the checker frames fail, the normals frames are drawn
    stage = registry.make("render", views=["front", "top"], modes=["normals", "checker"], size=48,
                          sheet="sheets/{model}.png")
    ctx = RunContext(out_dir=tmp_path, values={"model": "torus"}, cache_dir=tmp_path / "cache")
    (planned,) = stage.outputs(ctx)
    asset = registry.run([registry.make("load", sample="torus"), stage], None, ctx)
    assert str(planned) in asset.outputs.files
    sheet = np.asarray(Image.open(planned)).astype(int)
    assert sheet.shape == (36 + 2 * 48, 90 + 2 * 48, 3)
    normals = sheet[36:36 + 48, 90:90 + 48]
    failed = sheet[36 + 48:36 + 96, 90:90 + 48]
    assert normals.std() > 10  # a picture
    assert ((failed[..., 0] - failed[..., 1]) > 100).any()  # the red cross of a failed cell
    assert asset.metrics.screen == {}  # no UVs: nothing measured


TRUCK_RECIPE = """
name = "truck"
output = "out"
template = "{model}.glb"

[inputs]
model = ["%s"]

[[stage]]
use = "load"

[[stage]]
use = "render"
views = ["three-quarter"]
modes = ["pbr"]
size = 128
file = "{model}_{{view}}_{{mode}}.png"
"""


def _saturated(image: np.ndarray) -> float:
    """Share of pixels whose channels spread over more than 80 of 255 (the truck's blue-green logo)."""
    px = image.reshape(-1, 3).astype(int)
    return float(((px.max(1) - px.min(1)) > 80).mean())


def test_recipe_render_stage_draws_each_primitive_with_its_material_as_the_cli_does(data_dir, tmp_path):
    # one code path (texprep.render.job.with_file_materials): the recipe's frame is the command's
    from typer.testing import CliRunner

    from texprep.cli import app

    truck = data_dir / "gltf-reference" / "CesiumMilkTruck.glb"
    recipe = tmp_path / "truck.toml"
    recipe.write_text(TRUCK_RECIPE % truck)
    runner = CliRunner()
    res = runner.invoke(app, ["run", str(recipe), "-o", str(tmp_path / "out"), "--workers", "1"])
    assert res.exit_code == 0, res.output
    staged = np.asarray(Image.open(tmp_path / "out" / "CesiumMilkTruck_three-quarter_pbr.png"))
    res = runner.invoke(app, ["render", str(truck), "--size", "128", "-o", str(tmp_path / "cli.png")])
    assert res.exit_code == 0, res.output
    assert np.array_equal(staged, np.asarray(Image.open(tmp_path / "cli.png")))
    assert _saturated(staged) > 0.01  # the logo: the body's texture is drawn
    # the same stage over the mesh alone (the file's materials left out) has no logo
    plain = registry.run([registry.make("load", path=truck)], None, RunContext(out_dir=tmp_path))
    from texprep.render.env import sky_environment
    from texprep.render.scene import RenderOptions, render

    bare = render(plain, sky_environment(), RenderOptions(size=128)).image
    assert _saturated(bare) < _saturated(staged) / 4


def test_render_stage_turntable_frames_are_planned_stamped_and_one_output(tmp_path):
    # texprep render's turntable is this stage's (one composition): frames + webp, each stamped
    from texprep.image_record import image_record

    stage = registry.make("render", views=["front"], modes=["normals"], size=24, turntable=2, file="{model}.png")
    ctx = RunContext(out_dir=tmp_path, values={"model": "torus"}, cache_dir=tmp_path / "cache")
    planned = stage.outputs(ctx)
    assert [p.name for p in planned] == ["torus_000.png", "torus_001.png", "torus.webp"]
    asset = registry.run([registry.make("load", sample="torus"), stage], None, ctx)
    assert list(asset.outputs.files) == [str(p) for p in planned]
    for p in planned:
        rec, intact = image_record(p)
        assert intact and rec["command"] == "render"
    assert Image.open(planned[-1]).n_frames == 2
    assert asset.render.environment is None and asset.render.renderer


@pytest.mark.parametrize("opts, words", [({"views": ["front", "top"], "file": "{mode}.png"}, "needs {view}"),
                                         ({"turntable": 2, "sheet": "s.png"}, "turntable and sheet"),
                                         ({"turntable": 721}, "turntable must be a whole number"),
                                         ({"elevation": 95.0}, "elevation lie in")])
def test_render_stage_refuses_clashing_frames_when_made(opts, words):
    with pytest.raises(InputError, match=words):
        registry.make("render", **opts)
