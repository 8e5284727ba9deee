"""The bake on real data: max-planck with metal_plate (16-bit height) and denim_fabric.

Seams never crack, each vertex moves by exactly the sampled height, faces x4 per level, the
glb validates, normals are unit, tangents follow the reference MikkTSpace, closed stays closed.
"""

import numpy as np
import pytest
from gltf_validator import problems, validate_many
from mikk_reference import compare, reference_corner_tangents
from scipy.ndimage import map_coordinates

from texprep import registry
from texprep.bake_job import bake_file
from texprep.context import RunContext
from texprep.geometry.displace import load_height
from texprep.geometry.subdivide import boundary_edges, weld
from texprep.gltf import read_glb

PACKS = ["metal_plate", "denim_fabric"]


def _run(stages, tmp):
    return registry.run(stages, None, RunContext(out_dir=tmp, cache_dir=tmp / "cache"))


@pytest.fixture(scope="module")
def baked(data_dir, tmp_path_factory):
    """Per pack: the asset before displacement, after it (level 1) and the pack's height map."""
    tmp = tmp_path_factory.mktemp("bake")
    out = {}
    for pack in PACKS:
        head = [registry.make("load", path=data_dir / "models/max-planck.obj"),
                registry.make("material.ingest", pack=data_dir / "textures" / pack),
                registry.make("uv.xatlas"), registry.make("subdivide", level=1)]
        before = _run(head, tmp)
        after = _run([*head, registry.make("displace", scale=0.03, midlevel=0.4)], tmp)
        dmap = after.material.get("displacement")
        out[pack] = (before, after, load_height(dmap.path))
    return out


def _bake_glbs(data_dir, tmp, quantize, method="xatlas"):
    rows = []
    for pack in PACKS:
        glb = tmp / f"max-planck_{pack}.glb"
        s = bake_file(data_dir / "models/max-planck.obj", glb, pack=data_dir / "textures" / pack,
                      method=method, subdivide={"level": 1}, quantize=quantize)
        rows.append((pack, glb, s))
    return rows


@pytest.fixture(scope="module")
def glbs(data_dir, tmp_path_factory):
    """The bake as the CLI writes it (quantized)."""
    return _bake_glbs(data_dir, tmp_path_factory.mktemp("bake-glb"), True)


@pytest.fixture(scope="module")
def float_glbs(data_dir, tmp_path_factory):
    """--no-quantize: float attributes, so tangents can be held to the reference exactly (box
    charts: other seams than xatlas's, and seconds faster)."""
    return _bake_glbs(data_dir, tmp_path_factory.mktemp("bake-glb-float"), False, method="box")


def test_welded_positions_are_identical_across_all_seam_copies(baked):
    for pack, (_, after, _) in baked.items():
        mesh = after.mesh
        sv = mesh.source_vertex
        first = np.zeros(sv.max() + 1, np.int64)
        first[sv] = np.arange(len(sv))
        assert np.array_equal(mesh.positions, mesh.positions[first[sv]]), pack
        assert np.array_equal(mesh.normals, mesh.normals[first[sv]]), pack
        assert len(np.unique(sv)) < mesh.n_vertices, pack  # there are seams to test


def _reference_normals(pos, faces):
    n = np.zeros_like(pos)
    fn = np.cross(pos[faces[:, 1]] - pos[faces[:, 0]], pos[faces[:, 2]] - pos[faces[:, 0]])
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_each_vertex_moves_by_the_sampled_height_times_scale(baked):
    for pack, (before, after, height) in baked.items():
        b, a = before.mesh, after.mesh
        assert np.array_equal(b.source_vertex, a.source_vertex) and np.array_equal(b.uvs, a.uvs)
        sv = b.source_vertex
        nw = sv.max() + 1
        base = np.zeros((nw, 3))
        base[sv] = b.positions
        normals = _reference_normals(base, sv[b.indices])
        # scipy's bilinear, wrapping sampler at texel centres: (row, col) of the image
        hgt, wid = height.pixels.shape
        rows = (1.0 - b.uvs[:, 1]) * hgt - 0.5
        cols = b.uvs[:, 0] * wid - 0.5
        h_uv = map_coordinates(height.pixels, [rows, cols], order=1, mode="grid-wrap")
        h = np.bincount(sv, h_uv, minlength=nw) / np.bincount(sv, minlength=nw)  # seams: the average
        expect = base + normals * ((h - 0.4) * 0.03)[:, None]
        got = np.zeros((nw, 3))
        got[sv] = a.positions
        size = np.linalg.norm(base.max(0) - base.min(0))
        assert np.abs(got - expect).max() <= 1e-5 * size, pack
        moved = np.linalg.norm(got - base, axis=1)
        assert moved.max() > 0.01 * 0.03, pack  # it did move: the heights vary


def test_face_counts_per_level_and_euler(data_dir, tmp_path):
    head = [registry.make("load", path=data_dir / "models/sphere.ply"), registry.make("uv.spherical")]
    for scheme in ("midpoint", "loop"):
        for level in (0, 1, 2, 3):
            asset = _run([*head, registry.make("subdivide", level=level, scheme=scheme)], tmp_path)
            s = weld(asset.mesh, "source")
            assert len(s.faces) == 1280 * 4**level
            assert len(s.positions) - len(s.faces) * 3 // 2 + len(s.faces) == 2  # V - E + F of a sphere
            assert boundary_edges(s.faces, len(s.positions)) == 0
            r = np.linalg.norm(s.positions, axis=1)
            if scheme == "midpoint":  # flat: new points on the chords, inside the unit sphere
                assert r.max() <= 1.0 + 1e-6 and r.min() > 0.9
            else:  # Loop shrinks a coarse sphere a little, evenly
                assert r.min() > 0.9 and r.max() - r.min() < 0.05 + 0.02 * (level == 0)


def test_the_glbs_validate_with_no_errors_or_warnings(glbs, float_glbs):
    rows = glbs + float_glbs
    reports = validate_many([glb for _, glb, _ in rows])
    assert {str(g): problems(r) for (_, g, _), r in zip(rows, reports, strict=True) if problems(r)} == {}


def test_normals_unit_and_tangents_match_the_reference_mikktspace(float_glbs):
    for pack, glb, _ in float_glbs:
        mesh = read_glb(glb)
        assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-5), pack
        uv_gltf = np.column_stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]])
        ref, _ = reference_corner_tangents(mesh.positions, mesh.normals, uv_gltf, mesh.indices)
        real = (np.abs(ref[..., 3]) > 0) & (np.linalg.norm(ref[..., :3], axis=-1) > 0.5)
        ref_gltf = ref.copy()
        ref_gltf[..., 3] *= -1.0  # glTF's handedness is the opposite of MikkTSpace's on glTF uvs
        stats = compare(mesh.tangents[mesh.indices][real], ref_gltf[real])
        assert stats["mean"] <= 0.1 and stats["p99"] <= 1.0 and stats["same_w"] >= 0.999, (pack, stats)


def test_closed_surface_stays_closed_and_the_file_is_welded(glbs, data_dir):
    from texprep.geometry.io import load_mesh

    src = load_mesh(data_dir / "models/max-planck.obj")
    s0 = weld(src.replace(uvs=np.zeros((src.n_vertices, 2))))
    for pack, glb, summary in glbs:
        mesh = read_glb(glb)
        s = weld(mesh)  # by bit-equal position, as a viewer would see cracks
        assert boundary_edges(s.faces, len(s.positions)) == boundary_edges(s0.faces, len(s0.positions)), pack
        rows = np.column_stack([mesh.positions, mesh.normals, mesh.uvs, mesh.tangents]).astype(np.float32)
        assert len(np.unique(rows, axis=0)) == mesh.n_vertices, pack  # no two vertices agree in everything
        assert summary["triangles"] == mesh.n_faces == 4 * summary["faces_before"]


def test_bake_error_is_measured_and_falls_with_the_level(data_dir, tmp_path):
    errors = []
    for level in (0, 1, 2):
        s = bake_file(data_dir / "models/max-planck.obj", tmp_path / f"l{level}.glb",  # box: the unwrap is not the point
                      pack=data_dir / "textures/metal_plate", method="box", subdivide={"level": level})
        e = s["bake_error"]
        assert 0 < e["rms"] <= e["max"] and e["amplitude"] > 0
        assert e["rms_fraction"] == pytest.approx(e["rms"] / e["amplitude"])
        assert "bake error RMS" in s["line"]
        errors.append(e["rms"])
    assert errors[0] > errors[1] > errors[2]


def test_weld_merges_only_vertices_that_agree_in_every_written_attribute(data_dir):
    from texprep.geometry.io import load_mesh
    from texprep.geometry.subdivide import weld_vertices
    from texprep.types import Mesh

    src = load_mesh(data_dir / "models/sphere.ply")
    uv = src.positions[:, :2] * 0.5 + 0.5
    uv[0] += 0.25  # vertex 0's copies below differ in UV: they must stay apart
    n = src.n_vertices
    # every vertex doubled: faces alternate between the copies
    pos, uvs = np.concatenate([src.positions] * 2), np.concatenate([uv, uv])
    uvs[n] = uv[0] - 0.25
    idx = src.indices + n * (np.arange(src.n_faces) % 2)[:, None]
    mesh = Mesh(pos, idx, normals=np.concatenate([src.positions] * 2), uvs=uvs)
    out = weld_vertices(mesh)
    assert out.n_vertices == n + 1
    for attr in ("positions", "normals", "uvs"):  # every corner keeps its values
        assert np.array_equal(getattr(out, attr)[out.indices], getattr(mesh, attr)[mesh.indices]), attr


@pytest.mark.parametrize("shape", [(1, 1), (2, 7), (37, 53), (64, 64)])
def test_height_sampling_wraps_like_scipy_on_any_size_and_far_tiles(shape):
    from texprep.geometry.displace import HeightMap, sample

    rng = np.random.default_rng(sum(shape))
    pixels = rng.random(shape)
    uv = rng.random((5000, 2)) * 40 - 20  # twenty tiles either way
    uv[:4] = [[0.0, 0.0], [1.0, 1.0], [-1e-12, 2.0], [0.999999999, -0.0]]  # on and beside the edges
    hgt, wid = shape
    want = map_coordinates(pixels, [(1.0 - uv[:, 1]) * hgt - 0.5, uv[:, 0] * wid - 0.5], order=1, mode="grid-wrap")
    assert np.abs(sample(HeightMap(pixels, 16), uv) - want).max() < 1e-9


def test_height_sampling_in_blocks_gives_the_whole_arrays_bits(monkeypatch):
    """sample runs in blocks of SAMPLE_BLOCK points; every step is elementwise, so any block size
    gives the bits of one pass over the whole array (float64 and float32 maps)."""
    from texprep.geometry import displace

    rng = np.random.default_rng(3)
    uv = rng.random((10_007, 2)) * 6 - 3
    for pixels in (rng.random((37, 53)), rng.random((64, 64)).astype(np.float32)):
        h = displace.HeightMap(pixels, 16)
        whole = displace._sample(h, uv)
        monkeypatch.setattr(displace, "SAMPLE_BLOCK", 1000)
        blocked = displace.sample(h, uv)
        assert blocked.dtype == whole.dtype and blocked.tobytes() == whole.tobytes()


@pytest.mark.parametrize("model", ["max-planck.obj", "suzanne.obj", "xatlas-edge-cases"])
def test_edges_are_np_uniques_edges_and_slots(data_dir, model):
    """The packed-sort edge list is np.unique's: same sorted edges, same slot -> edge ids."""
    from texprep.geometry.io import load_mesh
    from texprep.geometry.subdivide import _edges

    paths = sorted((data_dir / "models" / model).glob("*.obj")) if "." not in model else [data_dir / "models" / model]
    rng = np.random.default_rng(3)
    for path in paths:
        mesh = load_mesh(path)
        faces = mesh.indices
        if len(faces) > 2:  # duplicate faces and a collapsed edge: edges shared by 3+ slots
            faces = np.concatenate([faces, faces[rng.integers(0, len(faces), 3)], faces[:1, [0, 0, 1]]])
        n = mesh.n_vertices
        key = np.minimum(faces, faces[:, [1, 2, 0]]).astype(np.int64) * n + np.maximum(faces, faces[:, [1, 2, 0]])
        uniq, inv = np.unique(key.ravel(), return_inverse=True)
        edges, slots = _edges(faces, n)
        assert np.array_equal(edges, np.column_stack([uniq // n, uniq % n])), path.name
        assert np.array_equal(slots, inv.reshape(-1, 3)), path.name


def test_the_jobs_bake_error_is_the_displace_stages(baked):
    """bake_error_of(before, after) (the job measures in a thread) equals displace's in-stage figure."""
    from texprep.stages.bake import bake_error_of

    for pack, (before, after, _) in baked.items():
        assert after.meta["bake_error"]["rms"] > 0, pack
        assert bake_error_of(before, after) == after.meta["bake_error"], pack
    before = baked[PACKS[0]][0]  # displace welding by position: the reference welds the same way
    after = registry.run([registry.make("displace", scale=0.03, midlevel=0.4, weld="position")], before, RunContext())
    assert bake_error_of(before, after) == after.meta["bake_error"]


def test_the_displaced_surface_measures_as_the_baked_one(baked, data_dir, tmp_path):
    """The job measures the displaced surface's L2 on displace's output, beside the stages after
    it: tangents copy vertices and weld merges only float32-equal ones, so the written mesh gives
    the same figure here."""
    from texprep.bake_job import _l2_stretch

    cases = {pack: after for pack, (_, after, _) in baked.items()}
    cases["box"] = _run([registry.make("load", path=data_dir / "models/max-planck.obj"),
                         registry.make("material.ingest", pack=data_dir / "textures" / PACKS[0]),
                         registry.make("uv.box"), registry.make("subdivide", level=1),
                         registry.make("displace", scale=0.03)], tmp_path)
    changed = 0
    for name, after in cases.items():
        written = registry.run([registry.make("tangents"), registry.make("weld")], after, RunContext())
        changed += written.mesh.n_vertices != after.mesh.n_vertices
        assert written.mesh.tangents is not None and after.mesh.tangents is None, name
        assert _l2_stretch(after) == _l2_stretch(written) > 1.0, name
    assert changed  # in one case at least the stages split or merged vertices


def test_dense_source_ids_group_as_np_unique_does():
    """weld by source_vertex skips np.unique's sort when the ids are 0..m-1, all present (as
    a subdivided mesh's are): the same unique values, first indices and inverse."""
    from texprep.geometry.subdivide import dense_groups

    rng = np.random.default_rng(5)
    dense = np.r_[np.arange(500), rng.integers(0, 500, 300)]
    rng.shuffle(dense)
    for key in (dense, np.arange(7), np.array([3, 3, 0, 1, 2, 0])):
        got, want = dense_groups(key), np.unique(key, return_index=True, return_inverse=True)
        assert got is not None
        for g, w in zip(got, want, strict=True):
            assert g.dtype == w.dtype and np.array_equal(g, w.ravel())
    for key in (np.array([0, 2, 2]), np.array([1, 1]), np.array([-1, 0]), np.zeros(0, np.int64)):
        assert dense_groups(key) is None  # a missing id, a negative one, nothing: np.unique runs


def test_subdivide_without_normals_bakes_the_same_glb(data_dir, tmp_path):
    """The bake's list runs subdivide with normals=false (displace makes its own from the welded
    positions): the same glb as with them, and the stage's result then has no normals."""
    head = [registry.make("load", path=data_dir / "models/max-planck.obj"),
            registry.make("material.ingest", pack=data_dir / "textures" / PACKS[0]), registry.make("uv.box")]
    outs = []
    for normals in (True, False):
        sub = registry.make("subdivide", level=1, normals=normals)
        assert (_run([*head, sub], tmp_path).mesh.normals is None) is not normals
        asset = _run([*head, sub, registry.make("displace"), registry.make("tangents"), registry.make("weld"),
                      registry.make("export.glb", name=f"n{normals}.glb")], tmp_path)
        outs.append(asset.meta["glb"])
    from pathlib import Path

    assert Path(outs[0]).read_bytes() == Path(outs[1]).read_bytes()
