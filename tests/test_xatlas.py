"""xatlas unwrap: invariants on real meshes, uniform scale, options, bad input, crash isolation."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest
import trimesh
import xatlas as xatlas_pkg

from texprep.errors import InputError, NativeCrash
from texprep.geometry.layout import apply_layout
from texprep.geometry.xatlas_unwrap import (
    XatlasOptions,
    xatlas,
    xatlas_layout,
)
from texprep.types import Mesh, UVLayout


def load(path: Path) -> Mesh:
    tm = trimesh.load(path, process=False, force="mesh")
    return Mesh(tm.vertices, tm.faces, name=path.name)


def from_trimesh(tm: trimesh.Trimesh, name: str) -> Mesh:
    return Mesh(tm.vertices, tm.faces, name=name)


def face_areas_3d(mesh: Mesh, layout: UVLayout) -> np.ndarray:
    tri = mesh.positions[layout.vmapping][layout.indices]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def signed_uv_areas(uv: np.ndarray, indices: np.ndarray) -> np.ndarray:
    tri = uv[indices]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def edge_scales(mesh: Mesh, layout: UVLayout, uv: np.ndarray | None = None):
    """|du| / 3D length on mostly-horizontal UV edges and |dv| / 3D length on mostly-vertical."""
    uv = layout.uv if uv is None else uv
    ends = np.concatenate(
        [layout.indices[:, [0, 1]], layout.indices[:, [1, 2]], layout.indices[:, [2, 0]]]
    )
    duv = np.abs(uv[ends[:, 1]] - uv[ends[:, 0]])
    p = mesh.positions[layout.vmapping]
    length = np.linalg.norm(p[ends[:, 1]] - p[ends[:, 0]], axis=1)
    ok = length > 1e-9
    horizontal = ok & (duv[:, 0] > 4 * duv[:, 1])
    vertical = ok & (duv[:, 1] > 4 * duv[:, 0])
    return duv[horizontal, 0] / length[horizontal], duv[vertical, 1] / length[vertical]


def check_invariants(mesh: Mesh, layout: UVLayout) -> None:
    assert layout.method == "xatlas"
    assert np.isfinite(layout.uv).all()
    assert len(layout.indices) == mesh.n_faces
    assert layout.vmapping.min() >= 0 and layout.vmapping.max() < mesh.n_vertices
    # every output face is its source face: same corners, same order
    np.testing.assert_array_equal(layout.vmapping[layout.indices], mesh.indices)
    assert len(layout.chart_ids) == mesh.n_faces and layout.chart_ids.min() >= 0
    assert layout.stats["seam_vertices"] == len(layout.uv) - len(np.unique(layout.vmapping))  # a count from a construction: the box test
    stats = layout.stats
    assert layout.n_charts == stats["n_charts"] + stats["ignored_faces"]
    assert 0 < stats["utilization"] <= 1
    assert stats["atlas_width"] > 0 and stats["atlas_height"] > 0 and stats["texels_per_unit"] > 0


def check_uniform_scale(mesh: Mesh, layout: UVLayout, tile_size: float) -> None:
    """UV area = 3D area / tile_size^2 overall and per face (median), and u-scale = v-scale."""
    a3 = face_areas_3d(mesh, layout)
    auv = np.abs(signed_uv_areas(layout.uv, layout.indices))
    assert auv.sum() / a3.sum() == pytest.approx(tile_size**-2, rel=0.02)
    ok = a3 > 1e-12 * a3.max()
    assert np.median(np.sqrt(auv[ok] / a3[ok])) == pytest.approx(1 / tile_size, rel=0.2)
    su, sv = edge_scales(mesh, layout)
    assert len(su) > 10 and len(sv) > 10
    assert np.median(su) / np.median(sv) == pytest.approx(1.0, abs=0.1)


# bunny with xatlas's defaults takes ~40 s (1,000+ piecewise charts); a chart-area cap keeps it ~6 s
REAL = {
    "spot": ("models/spot/spot_triangulated.obj", {}, 1.0, (10, 400)),
    "max-planck": ("models/max-planck.obj", {}, 0.25, (3, 400)),
    "suzanne": ("models/suzanne.obj", {}, 0.1, (8, 400)),
    "bunny": ("models/stanford-bunny.obj", {"max_chart_area": 0.057 / 100}, 0.05, (100, 2000)),
}


@pytest.fixture(scope="module")
def unwrapped(data_dir):
    cache: dict[str, tuple[Mesh, UVLayout]] = {}

    def get(key: str) -> tuple[Mesh, UVLayout]:
        if key not in cache:
            rel, opts, tile, _ = REAL[key]
            mesh = load(data_dir / rel)
            cache[key] = mesh, xatlas(mesh, options=XatlasOptions(**opts), tile_size=tile)
        return cache[key]

    return get


@pytest.mark.parametrize("key", list(REAL))
def test_real_meshes_keep_invariants_and_uniform_scale(unwrapped, key):
    mesh, layout = unwrapped(key)
    check_invariants(mesh, layout)
    _, _, tile, (lo, hi) = REAL[key]
    check_uniform_scale(mesh, layout, tile)
    assert lo <= layout.stats["n_charts"] <= hi
    # every chart laid out counter-clockwise (unmirrored) in tiles space
    areas = signed_uv_areas(layout.uv, layout.indices)
    per_chart = np.bincount(layout.chart_ids, areas, minlength=layout.n_charts)
    assert (per_chart >= 0).all()


def test_mirrored_charts_counts_the_charts_xatlas_laid_out_clockwise(unwrapped):
    # atlas space is xatlas's own packing, unflipped: its clockwise charts are the ones tiles flipped
    mesh, tiles = unwrapped("suzanne")
    atlas = xatlas(mesh, uv_space="atlas")
    np.testing.assert_array_equal(atlas.chart_ids, tiles.chart_ids)
    per_chart = np.bincount(atlas.chart_ids, signed_uv_areas(atlas.uv, atlas.indices), minlength=atlas.n_charts)
    clockwise = int((per_chart < 0).sum())
    assert clockwise > 0 and tiles.stats["mirrored_charts"] == clockwise


def test_chart_area_option_reaches_xatlas(unwrapped):
    mesh, layout = unwrapped("bunny")
    limit = REAL["bunny"][1]["max_chart_area"]
    chart_area = np.bincount(layout.chart_ids, face_areas_3d(mesh, layout))
    assert chart_area.max() <= limit * 1.05
    assert layout.stats["options"]["max_chart_area"] == limit


def test_atlas_space_is_square_corrected_unit_square(data_dir):
    mesh = load(data_dir / "models/spot/spot_triangulated.obj")
    layout = xatlas(mesh, uv_space="atlas", options=XatlasOptions(padding=2))
    check_invariants(mesh, layout)
    uv = layout.uv
    assert uv.min() >= 0 and uv.max() <= 1 and uv.max() > 0.95
    w, h = layout.stats["atlas_width"], layout.stats["atlas_height"]
    assert uv[:, 0].max() <= w / max(w, h) + 1e-6 and uv[:, 1].max() <= h / max(w, h) + 1e-6
    assert np.abs(signed_uv_areas(uv, layout.indices)).sum() <= layout.stats["utilization"] + 1e-3
    # back to texels: the same scale on u and v
    su, sv = edge_scales(mesh, layout, uv * max(w, h))
    assert np.median(su) / np.median(sv) == pytest.approx(1.0, abs=0.1)
    assert np.median(su) == pytest.approx(layout.stats["texels_per_unit"], rel=0.25)


def test_non_square_atlas_keeps_u_and_v_scale_equal():
    # a long thin box packs into a strongly non-square atlas: u/width, v/height would show it
    mesh = from_trimesh(trimesh.creation.box(extents=(8.0, 1.0, 0.25)), "box")
    layout = xatlas(mesh, tile_size=0.5)
    check_invariants(mesh, layout)
    # six flat sides, six charts: each of the 8 corners is in 3 charts, so 24 vertices, 16 of them new
    assert layout.stats["n_charts"] == 6 and len(layout.uv) == 24 and layout.stats["seam_vertices"] == 16
    w, h = layout.stats["atlas_width"], layout.stats["atlas_height"]
    assert max(w, h) / min(w, h) > 1.5
    # flat charts are isometries: every edge, whatever its direction, is 1 / tile_size per unit
    ends = np.concatenate([layout.indices[:, [0, 1]], layout.indices[:, [1, 2]]])
    duv = np.linalg.norm(layout.uv[ends[:, 1]] - layout.uv[ends[:, 0]], axis=1)
    p = mesh.positions[layout.vmapping]
    np.testing.assert_allclose(
        duv / np.linalg.norm(p[ends[:, 1]] - p[ends[:, 0]], axis=1), 2.0, rtol=1e-3
    )


def test_several_atlases_tiles_stay_uniform_and_atlas_space_refuses(data_dir):
    mesh = load(data_dir / "models/spot/spot_triangulated.obj")
    opts = XatlasOptions(resolution=256, texels_per_unit=300.0)
    layout = xatlas(mesh, options=opts)
    assert layout.stats["atlas_count"] > 1
    assert layout.stats["rescaled_charts"] > 0  # xatlas shrank charts to fit 256^2
    check_invariants(mesh, layout)
    check_uniform_scale(mesh, layout, 1.0)
    with pytest.raises(InputError, match="atlases of 256x256"):
        xatlas(mesh, options=opts, uv_space="atlas")


def test_resolution_option_bounds_the_atlas(data_dir):
    mesh = load(data_dir / "models/suzanne.obj")
    small = xatlas(mesh, options=XatlasOptions(resolution=256), uv_space="atlas")
    big = xatlas(mesh, options=XatlasOptions(resolution=1024), uv_space="atlas")
    # resolution alone only steers xatlas's texels_per_unit estimate: the side is about 256
    assert 128 <= max(small.stats["atlas_width"], small.stats["atlas_height"]) <= 320
    assert small.stats["texels_per_unit"] < big.stats["texels_per_unit"] / 2


def test_in_process_result_equals_isolated(data_dir):
    mesh = load(data_dir / "models/suzanne.obj")
    a = xatlas_layout(mesh, isolate=False, tile_size=0.2)
    b = xatlas_layout(mesh, isolate=True, tile_size=0.2)
    np.testing.assert_array_equal(a.vmapping, b.vmapping)
    np.testing.assert_allclose(a.uv, b.uv)


@pytest.mark.parametrize(
    "name", ["degenerate_edge", "duplicate_edge", "zero_length_edge", "double_sided"]
)
def test_xatlas_edge_cases_unwrap(data_dir, name):
    mesh = load(data_dir / f"models/xatlas-edge-cases/{name}.obj")
    layout = xatlas(mesh)
    check_invariants(mesh, layout)
    good = face_areas_3d(mesh, layout) > 1e-12
    assert np.all(np.abs(signed_uv_areas(layout.uv, layout.indices))[good] > 0)
    assert layout.stats["ignored_faces"] == int((~good).sum())


def test_all_zero_area_is_an_input_error(data_dir):
    mesh = load(data_dir / "models/xatlas-edge-cases/zero_area_face.obj")
    with pytest.raises(InputError, match="zero area"):
        xatlas(mesh)


@pytest.mark.parametrize(
    ("rel", "charts"), [("not_convex.obj", (10, 96)), ("gazebo.obj", (100, 730))]
)
def test_messy_meshes_unwrap(data_dir, rel, charts):
    mesh = load(data_dir / "models" / rel)
    layout = xatlas(mesh, tile_size=0.5)
    check_invariants(mesh, layout)
    assert charts[0] <= layout.stats["n_charts"] <= charts[1]
    a3 = face_areas_3d(mesh, layout)
    auv = np.abs(signed_uv_areas(layout.uv, layout.indices))
    assert auv.sum() / a3.sum() == pytest.approx(4.0, rel=0.02)


def test_icosphere6_native_crash_is_one_line_naming_method_and_model():
    mesh = from_trimesh(trimesh.creation.icosphere(subdivisions=6), "icosphere6.obj")
    with pytest.raises(NativeCrash) as info:
        xatlas(mesh)
    assert str(info.value) == "xatlas on 'icosphere6.obj': native crash (signal SIGSEGV)"
    with pytest.raises(NativeCrash, match=r"^unwrap ico: native crash"):
        xatlas(mesh, label="unwrap ico")


def test_timeout_is_a_native_crash(monkeypatch):
    # the child is stopped before it gets its call, so it can never answer, however fast xatlas is
    import texprep.isolate as isolate

    real = isolate.subprocess.Popen

    def frozen(*args, **kwargs):
        proc = real(*args, **kwargs)
        os.kill(proc.pid, signal.SIGSTOP)
        return proc

    monkeypatch.setattr(isolate.subprocess, "Popen", frozen)
    mesh = from_trimesh(trimesh.creation.box(), "box.obj")
    with pytest.raises(NativeCrash, match=r"^xatlas on 'box.obj': timed out after 0.3 s$"):
        xatlas(mesh, timeout=0.3)


def test_bad_input_is_refused_before_xatlas_runs():
    tri = Mesh(np.eye(3), [[0, 1, 2]], name="tri")
    with pytest.raises(InputError, match="no faces"):
        xatlas(Mesh(np.eye(3), np.zeros((0, 3)), name="empty"))
    with pytest.raises(InputError, match="non-finite"):
        xatlas(Mesh([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], [[0, 1, 2]]))
    with pytest.raises(InputError, match="tile_size"):
        xatlas(tri, tile_size=0)
    with pytest.raises(InputError, match="uv_space"):
        xatlas(tri, uv_space="pixels")
    with pytest.raises(InputError, match="use_input_mesh_uvs"):
        xatlas(tri, options=XatlasOptions(use_input_mesh_uvs=True))
    with pytest.raises(InputError, match="lower texels_per_unit"):
        xatlas(tri, options=XatlasOptions(texels_per_unit=1e6))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"padding": -1}, "padding must be a finite number >= 0"),
        ({"resolution": 512.5}, "resolution must be an integer"),
        ({"resolution": 10**6}, "resolution must be <= 16384"),
        ({"bilinear": "no"}, "bilinear must be true or false"),
        ({"texels_per_unit": float("nan")}, "texels_per_unit must be a finite"),
        ({"max_cost": 0.0}, "max_cost must be > 0"),
        ({"max_iterations": 0}, "max_iterations must be >= 1"),
    ],
)
def test_options_are_checked_up_front(kwargs, match):
    with pytest.raises(InputError, match=match):
        XatlasOptions(**kwargs)


def test_options_map_onto_xatlas_names():
    opts = XatlasOptions.from_kwargs(**{"texels-per-unit": 64, "blockAlign": True, "padding": 4})
    assert opts.texels_per_unit == 64.0 and isinstance(opts.texels_per_unit, float)
    assert opts.block_align and opts.padding == 4
    chart, pack = xatlas_pkg.ChartOptions(), xatlas_pkg.PackOptions()
    for target, kw in ((chart, opts.chart_kwargs()), (pack, opts.pack_kwargs())):
        for key, value in kw.items():
            setattr(target, key, value)  # AttributeError if a name were wrong
            assert getattr(target, key) == pytest.approx(value)
    assert pack.blockAlign is True and pack.padding == 4
    # our defaults are xatlas's defaults
    defaults = XatlasOptions()
    for key, value in defaults.chart_kwargs().items():
        assert getattr(xatlas_pkg.ChartOptions(), key) == pytest.approx(value)
    for key, value in defaults.pack_kwargs().items():
        assert getattr(xatlas_pkg.PackOptions(), key) == pytest.approx(value)
    with pytest.raises(InputError, match="unknown xatlas option 'pading'"):
        XatlasOptions.from_kwargs(pading=2)


def test_apply_layout_carries_attributes_through_vmapping(unwrapped):
    mesh, layout = unwrapped("suzanne")
    normals = mesh.positions / np.linalg.norm(mesh.positions, axis=1, keepdims=True).clip(1e-9)
    src = mesh.replace(normals=normals, tangents=np.tile([1.0, 0, 0, 1], (mesh.n_vertices, 1)))
    out = apply_layout(src, layout)
    np.testing.assert_array_equal(out.positions, mesh.positions[layout.vmapping])
    np.testing.assert_array_equal(out.normals, normals[layout.vmapping])
    np.testing.assert_array_equal(out.uvs, layout.uv)
    assert out.tangents is None and out.n_faces == mesh.n_faces and out.name == mesh.name
