"""Core data model: read-only arrays, shape checks, stages returning new Assets."""

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from texprep import registry
from texprep.errors import InputError
from texprep.plain import plain
from texprep.types import Asset, Mesh, Outputs, Source, UVLayout
from texprep.uv_options import uv_options

TRI = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)


def test_mesh_arrays_are_read_only_copies():
    pos = TRI.copy()
    mesh = Mesh(pos, [[0, 1, 2]])
    pos[0, 0] = 5.0  # the caller's array is not aliased
    assert mesh.positions[0, 0] == 0.0
    with pytest.raises(ValueError):
        mesh.positions[0, 0] = 1.0
    assert mesh.indices.dtype == np.int64


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"positions": np.zeros((3, 2)), "indices": [[0, 1, 2]]}, "positions must have shape"),
        ({"positions": TRI, "indices": [[0, 1, 3]]}, "indices must lie in"),
        ({"positions": TRI, "indices": [[0, 1, 2]], "uvs": np.zeros((2, 2))}, "uvs must have shape"),
    ],
)
def test_mesh_shape_errors_are_clear(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Mesh(**kwargs)


def test_uvlayout_checks_vmapping_length():
    with pytest.raises(ValueError, match="vmapping"):
        UVLayout(np.zeros((3, 2)), [[0, 1, 2]], [0, 1], "x", [0])


def test_asset_records_are_frozen_and_replace_keeps_the_original():
    a = Asset(mesh=Mesh(TRI, [[0, 1, 2]]), source=Source("a.obj", "a"))
    b = a.replace(outputs=a.outputs.wrote("x.glb", glb=True, web={"bytes": 1}).wrote("x.json"))
    assert a.outputs == Outputs() and b.source is a.source and b.mesh is a.mesh
    assert b.outputs == Outputs(files=("x.glb", "x.json"), glb="x.glb", web={"bytes": 1})
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.outputs.glb = "y.glb"
    assert plain(b)["outputs"]["files"] == ["x.glb", "x.json"] and a.texel_aspect == 1.0


@dataclass(frozen=True)
class CountOptions:
    step: int = 1


@registry.register("test.count", CountOptions)
def _count(asset, options, ctx):
    return asset.replace(notes=(*asset.notes, f"+{options.step}"))


@registry.register("test.bad", CountOptions)
def _bad(asset, options, ctx):
    return None


def test_the_runner_runs_stages_in_order_and_checks_result():
    seen = []
    stages = [registry.make("test.count"), registry.make("test.count", step=10)]
    asset = Asset(mesh=Mesh(TRI, [[0, 1, 2]]))
    out = registry.run(stages, asset, on_stage=lambda s: seen.append(s.options.step))
    assert out.notes == ("+1", "+10") and seen == [1, 10] and asset.notes == ()  # a new Asset each time
    with pytest.raises(TypeError, match="test.bad returned NoneType"):
        registry.make("test.bad")(out)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "planar"}, "unknown UV method"),
        ({"tile_size": 0}, "tile_size must be a positive number"),
        ({"repeat": -2}, "repeat"),
        ({"axis": "w"}, "axis"),
        ({"caps": True, "method": "box"}, "caps"),
        ({"uv_space": "atlas"}, "uv_space 'atlas' needs a chart method"),
        ({"method": "box", "repeat": 3}, "repeat applies"),
        ({"method": "xatlas", "axis": "z"}, "axis applies"),
        ({"method": "box", "center": (0, 0, 0)}, "center applies"),
        ({"method": "as-is", "tile_size": 2.0}, "tile_size applies to the projections only, not as-is"),
        ({"method": "box", "tiles": 2.0}, "unknown UV option 'tiles'"),
    ],
)
def test_uv_options_are_checked_before_any_work(kwargs, message):
    with pytest.raises(InputError, match=message) as err:
        uv_options(kwargs.pop("method", "spherical"), **kwargs)
    assert "--" not in err.value.message  # library errors name parameters, not CLI flags


def test_frozen_arrays_are_shared_not_copied_but_writable_bases_are_not():
    mesh = Mesh(TRI, [[0, 1, 2]])
    again = mesh.replace(name="again")
    assert again.positions is mesh.positions  # immutable: sharing is safe
    base = TRI.copy()
    view = base[:]
    view.setflags(write=False)  # read-only view of memory someone can still write
    m2 = Mesh(view, [[0, 1, 2]])
    base[0, 0] = 9.0
    assert m2.positions[0, 0] == 0.0


def test_the_uv_stages_take_the_uv_options_and_unset_values_drop():
    import texprep.stages  # noqa: F401  (registers)
    from texprep.uv_options import OPTIONS, AutoOptions, BoxOptions, candidate_options

    for method, cls in OPTIONS.items():
        assert registry.get(f"uv.{method}").options is cls  # one options model per stage
    flags = {"tile_size": None, "repeat": None, "axis": "auto", "caps": False, "uv_space": "tiles", "xatlas": None}
    assert uv_options("box", **flags) == BoxOptions() and uv_options("file") == OPTIONS["as-is"]()
    auto = AutoOptions(tile_size=2.0, caps=True, axis="z")
    assert candidate_options(auto, "cylindrical") == OPTIONS["cylindrical"](tile_size=2.0, caps=True, axis="z")
    assert candidate_options(auto, "box") == BoxOptions(tile_size=2.0)
