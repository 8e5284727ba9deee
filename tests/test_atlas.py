"""The atlas method: quality invariants on small meshes, against raw xatlas, determinism, errors.

Speed lives in benchmarks/bench_atlas.py; these tests check what must hold on any mesh.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from gltf_validator import problems, validate_many

from texprep.errors import InputError
from texprep.geometry.atlas import AtlasOptions, atlas_layout
from texprep.geometry.atlas_mesh import ChartMesh
from texprep.geometry.io import load_mesh
from texprep.metrics.distortion import measure, measure_layout
from texprep.metrics.overlap import uv_overlap
from texprep.types import Mesh

SMALL = ("spot/spot_triangulated.obj", "sphere.ply", "punctured-torus.obj", "gazebo.obj", "not_convex.obj", "suzanne.obj")


def _chart_stretch(mesh: Mesh, layout) -> tuple[np.ndarray, np.ndarray]:
    """Per chart L2 and L-infinity, each chart measured on its own (its own scale)."""
    l2, linf = [], []
    for c in np.unique(layout.chart_ids):
        f = layout.indices[layout.chart_ids == c]
        r = measure(mesh.positions[layout.vmapping], f, layout.uv, position_ids=layout.vmapping)
        if r["area_3d"] > 0:
            l2.append(r["l2_stretch"])
            linf.append(r["linf_stretch"])
    return np.array(l2), np.array(linf)


@pytest.mark.parametrize("name", SMALL)
def test_charts_are_flat_unflipped_within_bounds_and_do_not_overlap(data_dir, name):
    mesh = load_mesh(data_dir / "models" / name)
    opts = AtlasOptions()
    layout = atlas_layout(mesh, uv_space="atlas", options=AtlasOptions(padding=0))
    r = measure_layout(mesh, layout)
    assert r["flipped_faces"] == 0
    assert uv_overlap(layout.uv, layout.indices, 2048) == 0.0
    l2, linf = _chart_stretch(mesh, layout)
    assert l2.max() <= opts.max_l2 + 1e-9 and linf.max() <= opts.max_linf + 1e-9
    assert r["l2_stretch"] <= opts.max_l2 + 1e-3  # charts at one texel density: little added
    assert 0.0 <= layout.uv.min() and layout.uv.max() <= 1.0
    # the output copies source vertices only, and every face keeps its corners' positions
    assert np.array_equal(mesh.positions[layout.vmapping[layout.indices]], mesh.positions[mesh.indices])


def test_tiles_keep_world_scale_on_every_chart(data_dir):
    mesh = load_mesh(data_dir / "models" / "punctured-torus.obj")
    for tile in (1.0, 0.25):
        layout = atlas_layout(mesh, tile_size=tile)
        tri = layout.uv[layout.indices]
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        uv_area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum() / 2
        p = mesh.positions[mesh.indices]
        area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum() / 2
        assert math.isclose(uv_area * tile * tile, area, rel_tol=1e-9)  # each chart scaled to its area
        r = measure_layout(mesh, layout)
        assert r["texel_density"]["cv"] < 0.05


def test_vertices_split_only_where_charts_meet(data_dir):
    mesh = load_mesh(data_dir / "models" / "sphere.ply")
    layout = atlas_layout(mesh)
    cm = ChartMesh(mesh.positions, mesh.indices)
    same = layout.chart_ids[cm.f1] == layout.chart_ids[cm.f2]
    out = layout.indices.reshape(-1)
    # inside a chart both faces of an edge use the same output vertices at its ends
    assert np.array_equal(out[cm.c1a[same]], out[cm.c2a[same]])
    assert np.array_equal(out[cm.c1b[same]], out[cm.c2b[same]])
    # across charts they never do (the seam is cut)
    assert not np.any(out[cm.c1a[~same]] == out[cm.c2a[~same]])
    assert 2 <= layout.stats["n_charts"] <= 12


def test_as_good_as_raw_xatlas_on_spot(data_dir):
    """The issue's quality bar on a small mesh, against xatlas's defaults in the same run."""
    import xatlas

    mesh = load_mesh(data_dir / "models" / "spot" / "spot_triangulated.obj")
    atlas = xatlas.Atlas()
    atlas.add_mesh(mesh.positions.astype(np.float32), mesh.indices.astype(np.uint32))
    atlas.generate()
    vm, idx, uv = atlas.get_mesh(0)
    uv = uv.astype(np.float64) * (atlas.width, atlas.height) / max(atlas.width, atlas.height)
    vm = vm.astype(np.int64)
    x = measure(mesh.positions[vm], idx.astype(np.int64), uv)  # both welded by position
    layout = atlas_layout(mesh, uv_space="atlas", options=AtlasOptions(padding=0))
    a = measure(mesh.positions[layout.vmapping], layout.indices, layout.uv)
    assert a["l2_stretch"] <= x["l2_stretch"] * 1.005
    assert a["linf_stretch"] <= x["linf_stretch"] * 1.1
    assert layout.stats["n_charts"] <= 1.5 * atlas.chart_count
    assert a["seam_length"] <= 1.5 * x["seam_length"]
    assert a["flipped_faces"] == 0


def test_same_bytes_every_run_in_process_or_isolated(data_dir):
    mesh = load_mesh(data_dir / "models" / "max-planck.obj")
    one = atlas_layout(mesh, uv_space="atlas", isolate=False)
    two = atlas_layout(mesh, uv_space="atlas", isolate=True)
    for name in ("uv", "indices", "vmapping", "chart_ids"):
        assert getattr(one, name).tobytes() == getattr(two, name).tobytes()


def test_zero_area_faces_are_kept_apart(data_dir):
    mesh = load_mesh(data_dir / "models" / "sphere.ply")
    extra = np.array([[0, 0, 0]]) + mesh.indices[:1, :1]  # a face with one vertex three times
    bad = Mesh(mesh.positions, np.vstack([mesh.indices, extra]), name="sphere+1")
    layout = atlas_layout(bad)
    assert layout.stats["ignored_faces"] == 1
    assert layout.indices.shape == bad.indices.shape


def test_bad_input_is_one_clear_error():
    flat = Mesh(np.zeros((3, 3)), np.array([[0, 1, 2]]), name="flat")
    with pytest.raises(InputError, match="zero area"):
        atlas_layout(flat)
    for kw, text in (({"max_l2": 0.9}, "max_l2"), ({"max_angle": 95}, "max_angle"),
                     ({"padding": 1.5}, "padding"), ({"rotate_charts": 1}, "rotate_charts")):
        with pytest.raises(InputError, match=text):
            AtlasOptions(**kw)
    with pytest.raises(InputError, match="unknown atlas option"):
        AtlasOptions.from_kwargs(max_stretch=2)
    # a texel density whose atlas xatlas's packer cannot hold: refused up front, not a crash
    big = Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]), name="tri")
    with pytest.raises(InputError, match="texels_per_unit"):
        atlas_layout(big, uv_space="atlas", options=AtlasOptions(texels_per_unit=1e6))


def test_cli_unwrap_atlas_writes_a_valid_glb(data_dir, tmp_path):
    from test_unwrap_materials_and_axes import cli  # the suite's way to run the command line

    out = tmp_path / "suz.glb"
    res = cli("unwrap", data_dir / "models" / "suzanne.obj", "--method", "atlas", "-o", out, "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["method"] == "atlas" and summary["metrics"]["flipped_faces"] == 0
    (rep,) = validate_many([out])
    assert problems(rep) == []


def test_lscm_in_parts_and_threads_gives_the_bytes_of_one_system(data_dir, monkeypatch):
    """The charts are solved in parts (cut by chart id), above SPLIT_FACES in two threads: a
    chart's solution does not depend on the other charts of its system, so every split gives
    the same bytes as one system."""
    import texprep.geometry.atlas_flatten as flat
    from texprep.geometry.atlas_seeds import _graph, _grid_seeds, _partition

    mesh = load_mesh(data_dir / "models" / "max-planck.obj")
    cm = ChartMesh(mesh.positions, mesh.indices)
    label = _partition(_graph(cm), _grid_seeds(cm, 48), cm.nf)
    faces = np.flatnonzero(label >= 0)
    whole = flat._lscm(cm, faces, label).tobytes()
    for part_faces, split_faces in ((1000, 10**9), (1000, 1000), (7000, 1000)):
        monkeypatch.setattr(flat, "PART_FACES", part_faces)
        monkeypatch.setattr(flat, "SPLIT_FACES", split_faces)
        assert flat.lscm(cm, faces, label).tobytes() == whole


def test_directed_search_on_the_symmetric_dual_graph_is_the_undirected_one(data_dir):
    """_partition searches the (symmetric) dual graph as directed: the same sources as an
    undirected search, ties included (the sphere is full of equal distances)."""
    from scipy.sparse.csgraph import dijkstra

    from texprep.geometry.atlas_seeds import _graph, _grid_seeds, _partition

    for name in ("sphere.ply", "max-planck.obj"):
        mesh = load_mesh(data_dir / "models" / name)
        cm = ChartMesh(mesh.positions, mesh.indices)
        graph, seeds = _graph(cm), _grid_seeds(cm, 48)
        _, _, src = dijkstra(graph, directed=False, indices=seeds, min_only=True, return_predecessors=True)
        assert np.array_equal(_partition(graph, seeds, cm.nf), src)


def test_corner_angles_are_the_angle_formula_bit_for_bit():
    """uv_corner_angles and corner_angle (one corner each) give the numbers of the plain formula
    atan2(|n x p|, n . p) over the edges to the next and previous corner (np.roll, np.sum), bit
    for bit, degenerate faces included (a -0 dot product would turn 0 into pi)."""
    from texprep.geometry.atlas_mesh import corner_angle, uv_corner_angles

    rng = np.random.default_rng(3)
    cuv = rng.normal(size=(3000, 3, 2))
    cuv[::7, 1] = cuv[::7, 0]  # a zero-length edge
    cuv[::11] = 0.0  # a face collapsed to a point
    cuv[::13, 2] = -0.0
    cuv[::17, :, 0] = 1.0  # a face on a line
    nxt = np.roll(cuv, -1, axis=1) - cuv
    prv = np.roll(cuv, 1, axis=1) - cuv
    cross = nxt[..., 0] * prv[..., 1] - nxt[..., 1] * prv[..., 0]
    want = np.arctan2(np.abs(cross), (nxt * prv).sum(-1))
    assert uv_corner_angles(cuv).tobytes() == want.tobytes()
    corner = rng.integers(0, 3 * len(cuv), 5000)
    assert corner_angle(cuv, corner).tobytes() == want.reshape(-1)[corner].tobytes()


def test_crossings_count_what_a_test_of_every_pair_counts():
    """The hashed grid finds exactly the crossing pairs an all-pairs test finds, joined ends
    (the same vertex at the same UV) excepted and the same vertex at two UVs (a slit) counted."""
    from texprep.geometry.atlas_overlap import _cross, crossings

    rng = np.random.default_rng(5)
    n = 400
    group = rng.integers(0, 3, n)
    side = rng.integers(0, 2, n)
    a = rng.random((n, 2))
    b = a + rng.normal(scale=0.05, size=(n, 2))
    va, vb = rng.integers(0, 60, n), rng.integers(60, 120, n)
    b[1::9], vb[1::9] = a[::9][: len(b[1::9])], va[::9][: len(b[1::9])]  # chains: joined ends
    vb[2::9] = va[::9][: len(vb[2::9])]  # the same vertex at another UV: not joined
    p, q = np.triu_indices(n, 1)
    pick = (group[p] == group[q]) & (side[p] != side[q])
    p, q = p[pick], q[pick]

    def joined(x, y, ux, uy):
        return (x == y) & np.all(ux == uy, axis=1)

    ok = ~(joined(va[p], va[q], a[p], a[q]) | joined(va[p], vb[q], a[p], b[q])
           | joined(vb[p], va[q], b[p], a[q]) | joined(vb[p], vb[q], b[p], b[q]))
    p, q = p[ok], q[ok]
    want = np.bincount(group[p[_cross(a[p], b[p], a[q], b[q])]], minlength=3)
    assert want.sum() > 10  # the case is not trivial
    assert np.array_equal(crossings(group, side, a, b, va, vb, 3), want)


def test_merge_tests_only_border_faces_and_loses_nothing(data_dir, monkeypatch):
    """The merge checks crossings on border faces only (a union's boundary lies on its parts'
    borders): the same charts and bytes as checking every face of every union."""
    import texprep.geometry.atlas_merge as merge
    from texprep.geometry.atlas_seeds import initial_charts

    mesh = load_mesh(data_dir / "models" / "max-planck.obj")
    cm = ChartMesh(mesh.positions, mesh.indices)
    o = AtlasOptions()
    chart, cuv = initial_charts(cm, faces_per_seed=o.faces_per_seed, max_angle=o.max_angle, max_l2=o.max_l2,
                                max_linf=o.max_linf)
    kw = {"max_l2": o.max_l2, "max_linf": o.max_linf, "min_fill": o.min_fill}
    border = merge.merge_charts(cm, chart, cuv, **kw)
    glue = merge._glue  # every round: every face a border face
    monkeypatch.setattr(merge, "_glue", lambda cm, *rest: glue(cm, *rest[:-1], np.ones(cm.nf, dtype=bool)))
    every = merge.merge_charts(cm, chart, cuv, **kw)
    assert border[0].tobytes() == every[0].tobytes() and border[1].tobytes() == every[1].tobytes()
    assert len(np.unique(border[0])) < len(np.unique(chart)) / 5  # the merge did merge
