"""The stage registry and the stages: options checked by name, picklable, same results as the library."""

from __future__ import annotations

import dataclasses
import json
import pickle
import struct
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from gltf_validator import assert_valid

from texprep import registry
from texprep.context import RunContext
from texprep.errors import InputError
from texprep.geometry.tangents import compute_tangents_with_map
from texprep.geometry.unwrap import project
from texprep.gltf import write_glb
from texprep.metrics.distortion import measure_layout
from texprep.samples.models import MODELS
from texprep.samples.packs import write_sample_pack
from texprep.types import Asset
from texprep.uv_options import uv_options

REQUIRED = ("load", "material.ingest", "uv.spherical", "uv.cylindrical", "uv.box", "uv.xatlas",
            "uv.as-is", "uv.auto", "tangents", "metrics", "export.glb")


def _glb_json(path):
    raw = path.read_bytes()
    (length,) = struct.unpack_from("<I", raw, 12)
    return json.loads(raw[20 : 20 + length])


def _close(a, b, path=""):
    """Recursive equality of metric dicts, floats to 1e-12 relative."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        if b is None or not np.isfinite(b):  # the stage writes JSON-safe None for inf / nan
            assert a is None or not np.isfinite(a), path
        else:
            assert a == pytest.approx(b, rel=1e-12, abs=1e-15), path
    else:
        assert a == b, path


@pytest.mark.parametrize("name", REQUIRED)
def test_every_stage_is_registered_with_frozen_typed_options(name):
    sdef = registry.get(name)
    assert dataclasses.is_dataclass(sdef.options) and sdef.options.__dataclass_params__.frozen
    assert sdef.summary, f"{name} has no one-line docstring"
    assert set(sdef.defaults()) <= {f.name for f in dataclasses.fields(sdef.options)}


def test_option_errors_name_the_parameter_not_a_flag():
    with pytest.raises(InputError) as exc:
        registry.make("uv.box", tile_size=-1)
    assert "tile_size must be a positive number, got -1" in exc.value.message and "--" not in exc.value.message
    with pytest.raises(InputError, match=r"unknown option 'tile_sise' \(did you mean 'tile_size'\?\)"):
        registry.make("uv.box", tile_sise=1)
    with pytest.raises(InputError, match="option 'tile_size': expected a number, got 'big'"):
        registry.make("uv.box", tile_size="big")
    with pytest.raises(InputError, match=r"unknown stage 'uv.boxx' \(did you mean 'uv.box'\?\)"):
        registry.get("uv.boxx")
    with pytest.raises(InputError, match="axis must be one of"):
        registry.make("uv.spherical", axis="w")
    with pytest.raises(InputError, match="give path or sample"):
        registry.make("load")
    with pytest.raises(InputError, match="res must look like 1k"):
        registry.make("material.ingest", sample="tiles", res="huge")


def test_nested_xatlas_options_are_checked_by_name():
    with pytest.raises(InputError, match=r"option 'xatlas'.*unknown option 'max_cots' \(did you mean 'max_cost'\?\)"):
        registry.make("uv.xatlas", xatlas={"max_cots": 1.0})
    with pytest.raises(InputError, match="option 'xatlas'.*max_cost must be > 0"):
        registry.make("uv.xatlas", xatlas={"max_cost": 0.0})
    stage = registry.make("uv.xatlas", xatlas={"max_cost": 3})
    assert stage.options.xatlas.max_cost == 3.0


def test_stages_pickle_by_name_and_run_the_same():
    stages = [registry.make("load", sample="capsule"), registry.make("uv.cylindrical", caps=True, tile_size=0.5)]
    back = pickle.loads(pickle.dumps(stages))
    assert back == stages
    a, b = registry.run(stages), registry.run(back)
    assert np.array_equal(a.mesh.uvs, b.mesh.uvs) and a.mesh.uvs is not b.mesh.uvs


@pytest.mark.parametrize("method", ["box", "spherical", "cylindrical"])
def test_stage_list_writes_the_same_bytes_as_the_plain_functions(tmp_path, method):
    from texprep.geometry.layout import apply_layout

    ctx = RunContext(out_dir=tmp_path, values={"model": "bust", "method": method})
    stages = [registry.make("load", sample="bust"), registry.make(f"uv.{method}"),
              registry.make("tangents"), registry.make("export.glb")]
    asset = registry.run(stages, None, ctx)
    # the same work by the plain functions one level down, no stage involved
    mesh = MODELS["bust"]()
    layout = project(mesh, uv_options(method))
    split, tmap = compute_tangents_with_map(apply_layout(mesh, layout))
    ref = Asset(mesh=split)
    ours = tmp_path / f"bust_{method}.glb"
    assert asset.outputs.files == (str(ours),)
    assert ours.read_bytes() == write_glb(ref, tmp_path / "ref.glb", command="export.glb").read_bytes()
    assert np.array_equal(asset.mesh.source_vertex, layout.vmapping[tmap])


def test_metrics_stage_measures_what_measure_layout_measures():
    mesh = MODELS["torus"]()
    stages = [registry.make("load", sample="torus"), registry.make("uv.spherical"), registry.make("metrics")]
    asset = registry.run(stages)
    layout = asset.uv_layout
    _close(asset.metrics.uv, dict(measure_layout(mesh, layout)))
    after = registry.run([registry.make("tangents"), registry.make("metrics")], asset)
    assert after.mesh.n_vertices >= asset.mesh.n_vertices
    _close(after.metrics.uv, asset.metrics.uv)  # tangent splits change no distortion


def test_source_vertex_maps_every_output_vertex_back_to_the_loaded_mesh():
    loaded = MODELS["capsule"]()
    asset = registry.run([registry.make("load", sample="capsule"), registry.make("uv.box"), registry.make("tangents")])
    sv = asset.mesh.source_vertex
    assert sv.dtype == np.int64 and not sv.flags.writeable and len(sv) == asset.mesh.n_vertices
    assert asset.mesh.n_vertices > loaded.n_vertices  # there are seams
    assert np.array_equal(asset.mesh.positions, loaded.positions[sv])


def test_tangents_run_again_after_a_stage_moves_vertices():
    asset = registry.run([registry.make("load", sample="capsule"), registry.make("uv.spherical"), registry.make("tangents")])
    stretched = asset.mesh.positions * np.array([3.0, 1.0, 1.0])  # what a displace stage would do
    moved = asset.replace(mesh=asset.mesh.replace(positions=stretched, tangents=None))
    again = registry.make("tangents")(moved)
    ref, tmap = compute_tangents_with_map(moved.mesh.replace(source_vertex=None))
    assert np.array_equal(again.mesh.tangents, ref.tangents)
    # the tangents follow the stretch: they are not the ones computed before it
    assert not np.allclose(again.mesh.tangents[:, :3], asset.mesh.tangents[tmap][:, :3], atol=1e-3)
    assert np.array_equal(again.mesh.source_vertex, asset.mesh.source_vertex[tmap])


def test_two_uv_sets_are_written_as_texcoord_0_and_1(tmp_path):
    ctx = RunContext(out_dir=tmp_path, name_template="two.glb")
    first = registry.run([registry.make("load", sample="capsule"), registry.make("uv.box")], None, ctx)
    both = registry.run([registry.make("uv.cylindrical", uv_set=1), registry.make("tangents"),
                         registry.make("export.glb")], first, ctx)
    mesh = both.mesh
    assert [len(s) for s in mesh.uv_sets] == [mesh.n_vertices] * 2
    # set 0 is untouched at every face corner, set 1 is the cylindrical projection
    assert np.array_equal(mesh.uvs[mesh.indices], first.mesh.uvs[first.mesh.indices])
    lay = project(first.mesh, uv_options("cylindrical"))
    assert np.array_equal(mesh.uvs1[mesh.indices], lay.uv[lay.indices])
    assert not np.allclose(mesh.uvs1[mesh.indices], mesh.uvs[mesh.indices])
    assert both.uv1.method == "cylindrical" and both.uv.method == "box"
    attrs = _glb_json(tmp_path / "two.glb")["meshes"][0]["primitives"][0]["attributes"]
    assert {"TEXCOORD_0", "TEXCOORD_1", "TANGENT"} <= set(attrs)
    assert_valid(tmp_path / "two.glb")


def test_uv_set_1_needs_set_0_first():
    with pytest.raises(InputError, match="uv_set 1 needs UV set 0 first"):
        registry.run([registry.make("load", sample="capsule"), registry.make("uv.box", uv_set=1)])


def test_stage_before_load_is_one_clear_error():
    with pytest.raises(InputError, match="put a load stage before it"):
        registry.run([registry.make("uv.box")])


def _raw_pack(root, name="bricks", size=32):
    write_sample_pack(root / name, name=name, size=size)
    return root / name


def _ingest_in_child(pack, cache):
    ctx = RunContext(cache_dir=cache)
    asset = registry.run([registry.make("load", sample="capsule"), registry.make("material.ingest", pack=pack)], None, ctx)
    return str(asset.material.root)


def test_raw_pack_is_ingested_once_into_the_cache_even_by_parallel_cells(tmp_path):
    pack, cache = _raw_pack(tmp_path), tmp_path / "cache"
    with ProcessPoolExecutor(2) as pool:
        roots = list(pool.map(_ingest_in_child, [pack] * 4, [cache] * 4))
    folders = sorted((cache / "packs").iterdir())
    assert [f.name for f in folders if not f.name.startswith(".")] == [folders[0].name]
    assert len(folders) == 1, "a temporary folder was left behind"
    assert set(roots) == {str(folders[0])} and (folders[0] / "material.json").is_file()
    assert folders[0].name.startswith("bricks-")
    # a changed source file is another fingerprint: a second cache entry, the first one kept
    rough = next(p for p in sorted(pack.iterdir()) if "_rough_" in p.name)
    rough.write_bytes(next(p for p in sorted(pack.iterdir()) if "_ao_" in p.name).read_bytes())
    _ingest_in_child(pack, cache)
    assert len(list((cache / "packs").iterdir())) == 2


def test_an_ingested_pack_loads_as_it_is(tmp_path):
    from texprep.ingest import ingest_pack

    done = tmp_path / "done"
    ingest_pack(_raw_pack(tmp_path), done)
    root = _ingest_in_child(done, tmp_path / "cache")
    assert root == str(done) and not (tmp_path / "cache").exists()


def test_material_tile_size_and_aspect_reach_the_projection(tmp_path):
    from texprep.ingest import ingest_pack

    done = ingest_pack(_raw_pack(tmp_path), tmp_path / "done", tile_size_m=0.25)
    ctx = RunContext(cache_dir=tmp_path / "cache")
    with_pack = registry.run([registry.make("load", sample="capsule"), registry.make("material.ingest", pack=done.root),
                              registry.make("uv.box")], None, ctx)
    explicit = registry.run([registry.make("load", sample="capsule"), registry.make("uv.box", tile_size=0.25)])
    assert np.array_equal(with_pack.mesh.uvs, explicit.mesh.uvs)


@pytest.mark.slow
def test_auto_keeps_the_measured_winner_of_its_methods():
    from texprep.select import best_projection

    methods = ("box", "spherical", "cylindrical")
    asset = registry.run([registry.make("load", sample="bust"), registry.make("uv.auto", methods=methods)])
    best = best_projection(MODELS["bust"](), methods)
    auto = asset.uv.stats["auto"]
    assert asset.uv.method == best.method == auto["chosen"]
    assert auto["values"] == {m: r["l2_stretch"] for m, r in best.results.items()}
    alone = registry.run([registry.make("load", sample="bust"), registry.make(f"uv.{best.method}")])
    assert np.array_equal(asset.mesh.uvs, alone.mesh.uvs)
    with pytest.raises(InputError, match="methods: unknown"):
        registry.make("uv.auto", methods=["box", "planar"])


def test_as_is_keeps_the_files_uvs(data_dir):
    from texprep.geometry.io import load_mesh

    path = data_dir / "models" / "spot" / "spot_triangulated.obj"
    loaded = load_mesh(path)
    asset = registry.run([registry.make("load", path=path), registry.make("uv.as-is"), registry.make("metrics")])
    assert np.array_equal(asset.mesh.uvs[asset.mesh.indices], loaded.uvs[loaded.indices])
    assert asset.uv.method == "as-is"
    from texprep.select import measure_method

    report = measure_method(loaded, "as-is").metrics  # the report adds a few keys of its own
    _close(asset.metrics.uv, {k: report[k] for k in asset.metrics.uv})


def test_xatlas_atlas_as_uv_set_1_beside_a_tiling_set(tmp_path):
    obj = tmp_path / "cube.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
                   "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\n"
                   "f 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n")
    stages = [registry.make("load", path=obj), registry.make("uv.box", tile_size=0.5),
              registry.make("uv.xatlas", uv_space="atlas", uv_set=1), registry.make("tangents"),
              registry.make("export.glb", name="cube.glb")]
    isolated = registry.run(stages, None, RunContext(out_dir=tmp_path / "a"))
    inline = registry.run(stages, None, RunContext(out_dir=tmp_path / "b", isolate=False))
    assert np.array_equal(isolated.mesh.uvs1, inline.mesh.uvs1)
    uv1 = isolated.mesh.uvs1
    assert uv1.min() >= 0.0 and uv1.max() <= 1.0 and isolated.uv1.method == "xatlas"
    box_only = registry.run(stages[:2]).mesh  # the tiling set is kept corner for corner
    assert np.array_equal(isolated.mesh.uvs[isolated.mesh.indices], box_only.uvs[box_only.indices])
    assert_valid(tmp_path / "a" / "cube.glb")


def test_mesh_checks_its_uv_sets_and_source_vertex():
    from texprep.types import Mesh

    tri = dict(positions=np.eye(3), indices=[[0, 1, 2]])
    with pytest.raises(ValueError, match="uvs1 .* needs uvs"):
        Mesh(**tri, uvs1=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="source_vertex must have shape"):
        Mesh(**tri, source_vertex=[0, 1])
    m = Mesh(**tri, uvs=np.zeros((3, 2)), uvs1=np.ones((3, 2)), source_vertex=[2, 1, 0])
    assert len(m.uv_sets) == 2 and not m.source_vertex.flags.writeable and m.source_vertex.dtype == np.int64
    assert Mesh(**tri).uv_sets == ()


# ---------------------------------------------------------------- taps: measuring beside later stages
def test_a_tap_measures_the_asset_its_stage_left_beside_the_later_stages():
    import threading

    from texprep.registry import make, run

    seen = {}

    def count(asset, earlier):
        seen["thread"] = threading.current_thread().name
        return asset.mesh.n_vertices, asset.mesh.uvs is None

    def after(asset, earlier):  # a later tap may wait on an earlier one
        return earlier[0].result()[0] + asset.mesh.n_vertices

    tapped = {}
    out = run([make("load", sample="capsule"), make("uv.box"), make("tangents")], taps={0: count, 1: after},
              tapped=tapped)
    n_loaded, no_uvs = tapped[0]
    assert no_uvs and out.mesh.n_vertices >= tapped[1] - n_loaded > n_loaded  # box splits seams
    assert seen["thread"].startswith("texprep-tap")


def test_a_failing_tap_fails_the_run_and_a_failing_stage_is_not_hidden_by_a_tap():
    from texprep.errors import InputError
    from texprep.registry import make, run

    def boom(asset, earlier):
        raise ValueError("tap failed")

    with pytest.raises(ValueError, match="tap failed"):
        run([make("load", sample="capsule"), make("uv.box")], taps={0: boom})
    with pytest.raises(InputError, match="metrics"):  # the stage's error, once the tap is joined
        run([make("load", sample="capsule"), make("metrics")], taps={0: lambda a, e: a.mesh.n_faces})
