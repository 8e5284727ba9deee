"""Analytic projections: invariants on real meshes and closed forms on exact shapes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from texprep.geometry import projection as P
from texprep.geometry.io import load_mesh
from texprep.geometry.layout import apply_layout
from texprep.geometry.seams import weld_corners
from texprep.samples import models as samples
from texprep.types import Mesh

REAL = [
    "sphere.ply",
    "stanford-bunny.obj",
    "max-planck.obj",
    "igea.ply",
    "spot/spot_triangulated.obj",
    "gazebo.obj",
    "not_convex.obj",
    "suzanne.obj",
    "xatlas-edge-cases/degenerate_edge.obj",
    "xatlas-edge-cases/zero_area_face.obj",
    "xatlas-edge-cases/zero_length_edge.obj",
    "xatlas-edge-cases/duplicate_edge.obj",
    "xatlas-edge-cases/double_sided.obj",
]
METHODS = {
    "spherical": P.spherical,
    "cylindrical": P.cylindrical,
    "cylindrical_caps": lambda m, **k: P.cylindrical(m, caps=True, **k),
    "box": P.box,
}


@pytest.fixture(scope="module")
def real(data_dir):
    return {name: load_mesh(data_dir / "models" / name) for name in REAL}


def _mesh(t: trimesh.Trimesh) -> Mesh:
    return Mesh(t.vertices, t.faces)


def check_layout(mesh: Mesh, lay) -> None:
    assert np.isfinite(lay.uv).all()
    assert lay.vmapping.min() >= 0 and lay.vmapping.max() < mesh.n_vertices
    assert len(lay.chart_ids) == mesh.n_faces
    # the split mesh is the same surface: every face maps back to its source face
    assert np.array_equal(lay.vmapping[lay.indices], mesh.indices)
    out = apply_layout(mesh, lay)
    assert np.array_equal(out.positions[out.indices], mesh.positions[mesh.indices])
    used = len(np.unique(mesh.indices))
    assert lay.stats["n_split_vertices"] == len(lay.uv) - used  # counts: test_seam_and_pole_counts_follow_from_the_construction
    assert len(np.unique(lay.indices)) == len(lay.uv)  # no orphan output vertex


def _signed_area(tri_uv: np.ndarray) -> np.ndarray:
    e1, e2 = tri_uv[:, 1] - tri_uv[:, 0], tri_uv[:, 2] - tri_uv[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def u_extent(lay) -> np.ndarray:
    cu = lay.uv[lay.indices][..., 0]
    return cu.max(axis=1) - cu.min(axis=1)


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("name", REAL)
def test_invariants_on_real_meshes(real, name, method):
    mesh = real[name]
    lay = METHODS[method](mesh)
    check_layout(mesh, lay)
    if method != "box":
        # after seam splitting no face spans more than half a turn
        half = np.pi * lay.stats["radius"] * lay.stats["tiles_per_unit"]
        side = lay.chart_ids == 0
        assert (u_extent(lay)[side] <= half * (1 + 1e-9)).all()


def test_sphere_seam_is_split(real):
    mesh = real["sphere.ply"]
    lay = P.spherical(mesh, axis="y")
    turn = 2 * np.pi * lay.stats["radius"] * lay.stats["tiles_per_unit"]
    assert u_extent(lay).max() < 0.2 * turn  # unsplit seam faces would span ~a full turn
    assert lay.stats["seam_vertices"] > 0 and lay.stats["seam_faces"] > 0
    # each seam duplicate sits exactly one turn away from its source's other copy
    src, counts = np.unique(lay.vmapping, return_counts=True)
    dup = src[counts == 2]
    pole = np.abs(mesh.positions[:, 1]) > 0.999
    dup = dup[~pole[dup]]
    assert len(dup) == lay.stats["seam_vertices"]
    for s in dup:
        u = np.sort(lay.uv[lay.vmapping == s, 0])
        assert u[1] - u[0] == pytest.approx(turn)


def test_pole_faces_have_their_own_pole_vertex(real):
    mesh = real["sphere.ply"]
    lay = P.spherical(mesh, axis="y")
    poles = np.flatnonzero(np.hypot(mesh.positions[:, 0], mesh.positions[:, 2]) < 1e-9)
    assert len(poles) == 2
    n_faces = sum(int((mesh.indices == p).any(axis=1).sum()) for p in poles)
    assert lay.stats["pole_vertices"] == n_faces == 12  # two valence-6 poles
    for p in poles:
        copies = np.flatnonzero(lay.vmapping == p)
        faces = np.flatnonzero(np.isin(lay.indices, copies).any(axis=1))
        assert len(copies) == len(faces)  # one pole vertex per face, none shared
        for f in faces:
            corners = lay.indices[f]
            is_pole = np.isin(corners, copies)
            u = lay.uv[corners, 0]
            assert u[is_pole][0] == pytest.approx(u[~is_pole].mean())
    # v at the poles is 0 and pi R (world units at the equator)
    v_span = np.pi * lay.stats["radius"] * lay.stats["tiles_per_unit"]
    assert lay.uv[:, 1].min() == pytest.approx(0.0, abs=1e-12)
    assert lay.uv[:, 1].max() == pytest.approx(v_span)


@pytest.mark.parametrize("tile", [1.0, 0.25])
def test_cylinder_maps_without_stretch(tile):
    r, height = 0.7, 3.0
    mesh = _mesh(trimesh.creation.cylinder(radius=r, height=height, sections=64))
    lay = P.cylindrical(mesh, tile_size=tile)
    check_layout(mesh, lay)
    assert np.allclose(lay.stats["axis"], [0, 0, 1])
    assert lay.stats["radius"] == pytest.approx(r)
    side = np.ptp(mesh.positions[mesh.indices][..., 2], axis=1) > 1e-9  # caps are flat in z
    idx, out = mesh.indices[side], lay.indices[side]
    for a, b in ((0, 1), (1, 2), (2, 0)):
        d3 = np.linalg.norm(mesh.positions[idx[:, a]] - mesh.positions[idx[:, b]], axis=1)
        duv = np.linalg.norm(lay.uv[out[:, a]] - lay.uv[out[:, b]], axis=1)
        ratio = duv / d3 * tile
        # arc (u) vs chord (3D) on a 64-gon is 1.0004: well inside 1 %
        assert np.allclose(ratio, 1.0, rtol=0.01)
    assert np.ptp(lay.uv[:, 1]) == pytest.approx(height / tile)


def test_cylinder_caps_are_planar_unmirrored_charts():
    mesh = samples.cylinder(radius=0.5, height=2.0, sections=48)
    lay = P.cylindrical(mesh, caps=True, tile_size=0.5)
    check_layout(mesh, lay)
    assert set(np.unique(lay.chart_ids)) == {0, 1, 2}
    assert lay.stats["pole_vertices"] == 0  # cap centres belong to the caps now
    cap = lay.chart_ids > 0
    a = lay.uv[lay.indices]
    signed = _signed_area(a)
    t = trimesh.Trimesh(mesh.positions, mesh.indices, process=False)
    assert np.allclose(signed[cap], t.area_faces[cap] / 0.25)  # planar, world units
    assert (signed > 0).all()
    # charts do not share vertices
    for k in (1, 2):
        assert not np.intersect1d(lay.indices[lay.chart_ids == k], lay.indices[~cap]).size


def test_box_charts_are_not_mirrored(real):
    for mesh in (real["sphere.ply"], real["stanford-bunny.obj"], _mesh(trimesh.creation.box())):
        lay = P.box(mesh)
        check_layout(mesh, lay)
        a = lay.uv[lay.indices]
        signed = _signed_area(a)
        t = trimesh.Trimesh(mesh.positions, mesh.indices, process=False)
        ok = t.area_faces > 1e-12
        assert (signed[ok] > 0).all()
        for k in range(6):  # charts are separate
            inside = lay.indices[lay.chart_ids == k]
            assert not np.intersect1d(inside, lay.indices[lay.chart_ids != k]).size
    # a sphere is symmetric under the box's six directions: each chart holds about a sixth of it
    sphere = real["sphere.ply"]
    lay = P.box(sphere)
    assert set(lay.stats["charts_used"]) == set(range(6))
    tri = sphere.positions[sphere.indices]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    np.testing.assert_allclose(np.bincount(lay.chart_ids, area, 6) / area.sum(), 1 / 6, rtol=0.05)


def test_box_world_units():
    mesh = _mesh(trimesh.creation.box(extents=(2.0, 3.0, 4.0)))
    lay = P.box(mesh, tile_size=0.5)
    for k, (du, dv) in enumerate([(4, 3), (4, 3), (2, 4), (2, 4), (2, 3), (2, 3)]):
        uv = lay.uv[np.unique(lay.indices[lay.chart_ids == k])]
        assert np.allclose(np.ptp(uv, axis=0), (du / 0.5, dv / 0.5))


@pytest.mark.parametrize("method", ["spherical", "cylindrical", "box"])
def test_halving_tile_size_doubles_uvs(real, method):
    mesh = real["max-planck.obj"]
    one, half = METHODS[method](mesh, tile_size=1.0), METHODS[method](mesh, tile_size=0.5)
    assert np.array_equal(one.indices, half.indices)
    assert np.allclose(half.uv, 2.0 * one.uv)


@pytest.mark.parametrize("n", [1, 3])
def test_repeat_gives_n_tiles_around(real, n):
    sphere = P.spherical(real["sphere.ply"], axis="y", repeat=n)
    assert sphere.stats["tiles_per_unit"] * 2 * np.pi * sphere.stats["radius"] == pytest.approx(n)
    # every vertex sits at its longitude's u in [0, n], or one turn (n) further on the seam
    p = real["sphere.ply"].positions[sphere.vmapping]
    expected = (np.arctan2(p[:, 0], p[:, 2]) + np.pi) / (2 * np.pi) * n
    pole = np.hypot(p[:, 0], p[:, 2]) < 1e-9
    off = sphere.uv[~pole, 0] - expected[~pole]
    assert np.allclose(np.minimum(np.abs(off), np.abs(off - n)), 0.0, atol=1e-9)
    assert np.isclose(off, n).sum() == sphere.stats["seam_vertices"] > 0
    assert np.ptp(sphere.uv[:, 1]) == pytest.approx(n / 2)  # square texels: v at the same scale
    cyl = samples.cylinder(radius=0.5, height=2.0)
    lay = P.cylindrical(cyl, axis="y", repeat=n)
    assert np.ptp(lay.uv[:, 1]) == pytest.approx(2.0 * n / (2 * np.pi * 0.5))
    assert 0.95 * n < np.ptp(lay.uv[: cyl.n_vertices, 0]) <= n + 1e-12


def test_auto_axis(real):
    assert abs(P.principal_axis(real["max-planck.obj"])[1]) > 0.95  # the bust stands on Y
    assert np.array_equal(P.principal_axis(real["sphere.ply"]), [0, 1, 0])  # tie: +Y
    assert np.array_equal(P.principal_axis(samples.capsule()), [0, 1, 0])
    assert np.array_equal(P.principal_axis(_mesh(trimesh.creation.cylinder(0.2, 2.0))), [0, 0, 1])
    a, right, front = P.axis_frame([0, 0, -2])
    assert np.allclose(a, [0, 0, 1]) and np.allclose(np.cross(right, a), front)
    for axis in ("x", "y", "z", [1.0, 1.0, 0.0]):
        check_layout(real["suzanne.obj"], P.spherical(real["suzanne.obj"], axis=axis))


def test_bad_parameters(real):
    mesh = real["sphere.ply"]
    for kwargs in ({"axis": "w"}, {"axis": [0, 0, 0]}, {"tile_size": 0}, {"repeat": -1}):
        with pytest.raises(ValueError):
            P.spherical(mesh, **kwargs)
    with pytest.raises(ValueError):
        P.box(mesh, tile_size=-1.0)


def test_weld_corners_rules():
    idx = np.array([[0, 1, 2], [2, 1, 3]])
    uv = np.array([[[0, 0], [1, 0], [0, 1]], [[0, 1], [1, 0], [1, 1]]], float)
    assert len(weld_corners(uv, idx)[0]) == 4
    near = uv.copy()
    near[1, 0, 0] += 1e-13
    assert len(weld_corners(near, idx)[0]) == 4  # within tolerance
    far = uv.copy()
    far[1, 0, 0] += 1.0
    out_uv, out_idx, vmap = weld_corners(far, idx)
    assert len(out_uv) == 5 and np.array_equal(vmap[out_idx], idx)
    assert np.array_equal(out_uv[out_idx], far)
    assert len(weld_corners(uv, idx, chart=np.array([0, 1]))[0]) == 6
    unique = np.zeros((2, 3), bool)
    unique[:, 1] = True
    assert len(weld_corners(uv, idx, unique=unique)[0]) == 5


def test_sample_models_are_deterministic_and_closed():
    from texprep.geometry.validate import mesh_report

    for make in samples.MODELS.values():
        a, b = make(), make()
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.indices, b.indices)
        r = mesh_report(a)
        assert r["closed"] and r["degenerate_faces"] == 0 and r["connected_components"] == 1
        assert trimesh.Trimesh(a.positions, a.indices, process=False).volume > 0  # outward
        check_layout(a, P.spherical(a))
    bust = samples.bust()
    assert np.argmax(np.ptp(bust.positions, axis=0)) == 1  # elongated along Y
    lay = P.cylindrical(bust)
    assert np.allclose(lay.stats["axis"], [0, 1, 0]) and lay.stats["pole_vertices"] > 0


def _welded_lat_long(rows: int, cols: int, offset: float) -> Mesh:
    """A welded lat-long sphere: one vertex per pole, rows - 1 rings of cols, no seam split."""
    t = np.linspace(0, np.pi, rows + 1)[1:-1]
    p = 2 * np.pi * (np.arange(cols) + offset) / cols
    tt, pp = np.meshgrid(t, p, indexing="ij")
    ring = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], -1).reshape(-1, 3)
    pos = np.r_[[[0.0, 0, 1]], ring, [[0.0, 0, -1]]]
    g = 1 + np.arange((rows - 1) * cols).reshape(rows - 1, cols)
    tris = []
    for j in range(cols):
        k = (j + 1) % cols
        tris += [[0, g[0, j], g[0, k]], [len(pos) - 1, g[-1, k], g[-1, j]]]
        for i in range(rows - 2):
            tris += [[g[i, j], g[i + 1, j], g[i + 1, k]], [g[i, j], g[i + 1, k], g[i, k]]]
    return Mesh(pos, np.array(tris))


@pytest.mark.parametrize("method", ["spherical", "cylindrical"])
@pytest.mark.parametrize(("rows", "cols", "offset"), [(6, 8, 0.5), (5, 12, 0.25), (6, 8, 0.0)])
def test_seam_and_pole_counts_follow_from_the_construction(method, rows, cols, offset):
    # one meridian of ring vertices is duplicated (rows - 1), the faces of one column straddle
    # it (2 (rows - 2) + 2), and each pole becomes one vertex per pole face (cols each)
    mesh = _welded_lat_long(rows, cols, offset)
    lay = METHODS[method](mesh, axis="z", center=(0, 0, 0))
    assert lay.stats["seam_vertices"] == rows - 1
    assert lay.stats["seam_faces"] == 2 * (rows - 2) + 2
    assert lay.stats["pole_vertices"] == 2 * cols
    assert lay.stats["n_split_vertices"] == (rows - 1) + 2 * (cols - 1)
    assert len(lay.uv) == mesh.n_vertices + (rows - 1) + 2 * (cols - 1)
    turn = 2 * np.pi * lay.stats["radius"] * lay.stats["tiles_per_unit"]
    assert u_extent(lay).max() <= turn / cols * (1 + 1e-9)  # no face wraps round the seam


# -------------------------------------------- fast paths: the same arrays as the general rules


def _brute_seam_faces(idx: np.ndarray, lon: np.ndarray, pole: np.ndarray) -> np.ndarray:
    """The seam rule on every face: span over pi - 1e-9 or a pole corner."""
    lc = lon[idx]
    span = lc.max(axis=1) - lc.min(axis=1)
    return np.flatnonzero((span > np.pi - 1e-9) | pole[idx].any(axis=1))


def test_octant_screen_keeps_exactly_the_seam_faces(real):
    for name in ("sphere.ply", "max-planck.obj", "spot/spot_triangulated.obj", "gazebo.obj"):
        mesh = real[name]
        for axis in ("auto", "x", "y", "z", [1.0, 1.0, 0.0]):
            fr = P._Frame(mesh, None, axis)
            lon = np.arctan2(fr.x, fr.y)
            pole = fr.rho <= 0.05 * fr.rho.max()  # a wide pole: many pole faces too
            found = P._seam_faces(fr.idx, lon, pole)
            assert np.array_equal(found, _brute_seam_faces(fr.idx, lon, pole)), (name, axis)
            assert len(found) > 0
    # longitudes on the octant edges, at +-pi, NaN, and pairs just either side of pi - 1e-9
    rng = np.random.default_rng(7)
    edges = np.pi * np.arange(-4, 5) / 4
    near = np.array([-0.5, -0.5 + np.pi - 1e-9, -0.5 + np.pi - 1.1e-9, -0.5 + np.pi - 0.9e-9])
    lon = np.concatenate([rng.uniform(-np.pi, np.pi, 300), edges, np.nextafter(edges, 0), near, [np.nan]])
    idx = rng.integers(0, len(lon), (20000, 3))
    idx[:50] = rng.choice(len(lon) - len(near) - 1 + np.arange(len(near)), (50, 3))
    pole = rng.random(len(lon)) < 0.01
    found = P._seam_faces(idx, lon, pole)
    assert np.array_equal(found, _brute_seam_faces(idx, lon, pole))
    assert 0 < len(found) < len(idx)


def _box_by_corners(mesh: Mesh, tile_size: float):
    """box's layout the general way: per-corner UVs welded corner by corner (weld_flat)."""
    from texprep.geometry.seams import weld_flat
    from texprep.geometry.validate import face_cross_t

    pos_t, idx_t = np.ascontiguousarray(mesh.positions.T), np.ascontiguousarray(mesh.indices.T)
    cross = face_cross_t(pos_t, idx_t)
    dom = np.argmax(np.abs(cross), axis=0)
    chart = 2 * dom + (cross[dom, np.arange(mesh.n_faces)] < 0)
    lo, hi = pos_t.min(axis=1), pos_t.max(axis=1)
    uvs = []
    for j in (0, 1):
        ax, sg = P._BOX[chart, 2 * j], P._BOX[chart, 2 * j + 1]
        coord = pos_t[ax[None, :], idx_t]
        uvs.append((np.where(sg > 0, coord - lo[ax], hi[ax] - coord) / tile_size).ravel())
    uv, out, vmap = weld_flat(uvs[0], uvs[1], idx_t.ravel(), np.tile(chart, 3))
    return uv, out.reshape(3, -1).T, vmap, chart


def test_box_weld_by_vertex_and_chart_equals_the_corner_weld(real):
    meshes = [real[n] for n in REAL] + [_mesh(trimesh.creation.box()), samples.cylinder()]
    for mesh in meshes:
        for tile in (1.0, 0.3):
            lay = P.box(mesh, tile_size=tile)
            uv, out, vmap, chart = _box_by_corners(mesh, tile)
            assert np.array_equal(lay.uv, uv) and np.array_equal(lay.indices, out), mesh.name
            assert np.array_equal(lay.vmapping, vmap) and np.array_equal(lay.chart_ids, chart)
    # a NaN or infinite coordinate takes the corner weld itself (NaN UVs never weld)
    sphere = real["sphere.ply"]
    for bad in (np.nan, np.inf):
        pos = sphere.positions.copy()
        pos[3, 0] = bad
        mesh = Mesh(pos, sphere.indices)
        with np.errstate(invalid="ignore"):
            lay = P.box(mesh)
            uv, out, vmap, _ = _box_by_corners(mesh, 1.0)
        assert np.array_equal(lay.uv, uv, equal_nan=True) and np.array_equal(lay.indices, out)
        assert np.array_equal(lay.vmapping, vmap)


def test_bit_exact_helpers_keep_values_and_memory_layout(real):
    mesh = real["max-planck.obj"]
    pos_t = np.ascontiguousarray(mesh.positions.T)
    sample = np.ascontiguousarray(mesh.indices[::3].T)
    # the fits' matmuls sum in a layout-dependent order: same values and same strides
    for fast, slow in zip(P._corners(pos_t, sample, mesh.positions), P._corners(pos_t, sample), strict=True):
        assert np.array_equal(fast, slow) and fast.strides == slow.strides
    a, b = P._corners(pos_t, sample)[:2]
    fast, slow = P._cross_rows(a, b), np.cross(a, b, axis=0)
    assert np.array_equal(fast, slow) and fast.strides == slow.strides
    u, v = mesh.positions[:, 0], mesh.positions[:, 1]
    assert np.array_equal(P._columns(u, v, 0.7), np.stack([u * 0.7, v * 0.7], axis=1))
    assert np.array_equal(P._columns(u, v, 0.7, 3.0), np.stack([u * 0.7, v * 3.0], axis=1))


def _collided(mesh: Mesh) -> Mesh:
    """``mesh`` plus a copy of vertex 0 one float64 step away (one float32 point with it), used
    by vertex 0's first face, and an unreferenced vertex."""
    pos = np.vstack([mesh.positions, [np.nextafter(mesh.positions[0], np.inf)], [[9.0, 9.0, 9.0]]])
    idx = mesh.indices.copy()
    f = np.flatnonzero((idx == 0).any(axis=1))[0]
    idx[f][idx[f] == 0] = mesh.n_vertices
    uvs = None if mesh.uvs is None else np.vstack([mesh.uvs, mesh.uvs[:1] + 0.5, [[0.0, 0.0]]])
    return Mesh(pos, idx, uvs=uvs, name=mesh.name)


def test_summary_seam_count_is_seam_vertex_count_of_the_written_layout(real):
    from texprep.geometry.layout import as_written
    from texprep.geometry.rows import bits
    from texprep.geometry.unwrap import UnwrapOptions, project, written_points
    from texprep.metrics.charts import seam_vertex_count, weld_positions

    cases = [real[n] for n in REAL[:8]] + [_collided(real["spot/spot_triangulated.obj"]), _collided(real["sphere.ply"])]
    kinds = set()
    for mesh in cases:
        ids, n = written_points(mesh.positions)
        kinds.add(ids is None)
        exact = weld_positions(as_written(mesh.positions, None)[0])
        assert n == exact.max() + 1
        if ids is None:
            assert n == mesh.n_vertices
        else:  # the same partition: each id maps onto one exact id and back
            pairs = np.unique(np.stack([ids, exact]), axis=1)
            assert pairs.shape[1] == n == len(np.unique(pairs[0])) == len(np.unique(pairs[1]))
        methods = ["spherical", "cylindrical", "box"] + (["as-is"] if mesh.uvs is not None else [])
        methods += ["atlas"] if mesh.n_faces < 10000 else []  # a chart method: its own welding
        for method in methods:
            lay = project(mesh, UnwrapOptions(method=method))
            pos, uv = as_written(mesh.positions[lay.vmapping], lay.uv)
            assert lay.stats["seam_vertices"] == seam_vertex_count(pos, uv, lay.indices), (mesh.name, method)
    assert kinds == {True, False}  # both the sort's shortcut and the grouping ran
    assert written_points(np.array([[0.0, 1, 2], [-0.0, 1, 2]]))[1] == 1  # -0 and +0: one point
    assert bits(np.array([-0.0]))[0] == 0  # as seam_vertex_count has it


BLAS_PROBE = """
import hashlib, sys
from texprep.geometry.io import load_mesh
from texprep.geometry.unwrap import UnwrapOptions, project
h = hashlib.sha256()
for name in ("stanford-bunny.obj", "max-planck.obj"):
    mesh = load_mesh(sys.argv[1] + "/models/" + name)
    for method in ("spherical", "cylindrical", "box"):
        lay = project(mesh, UnwrapOptions(method=method))
        for a in (lay.uv, lay.indices, lay.vmapping):
            h.update(a.tobytes())
print(h.hexdigest())
"""


def test_projections_do_not_depend_on_the_blas_thread_count(data_dir):
    """The axis fit and the scale sum with numpy, not BLAS (whose split over threads changed the
    last bits): one BLAS thread and as many as the machine has give the same bytes."""
    import os
    import subprocess
    import sys

    digests = set()
    for threads in ("1", str(max(2, os.cpu_count() or 2))):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}
        out = subprocess.run([sys.executable, "-c", BLAS_PROBE, str(data_dir)], env=env, capture_output=True,
                             text=True, timeout=300, check=True)
        digests.add(out.stdout.strip())
    assert len(digests) == 1
