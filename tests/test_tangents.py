"""MikkTSpace tangents: per corner against the reference (npm `mikktspace`, WASM) and glTF rules."""

from __future__ import annotations

import numpy as np
import pytest
from mikk_reference import angle_deg, compare, load_gltf_primitives, reference_corner_tangents

from texprep.errors import InputError
from texprep.geometry.tangents import compute_tangents, compute_tangents_with_map, corner_tangents
from texprep.types import Mesh

REFERENCE_FILES = [
    "blender_io_01_textured_sphere/01_textured_sphere.gltf",
    "blender_io_02_suzanne/02_suzanne.gltf",
    "FlightHelmet_geometry/FlightHelmet.gltf",
    "DamagedHelmet.glb",
]


def uv_sphere(seg: int = 32, rings: int = 16) -> Mesh:
    """Lat-long sphere split at the seam, one pole vertex per segment (as Blender builds it)."""
    th = np.linspace(0, np.pi, rings + 1)
    ph = np.linspace(0, 2 * np.pi, seg + 1)
    t, p = np.meshgrid(th, ph, indexing="ij")
    pos = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
    uv = np.stack([p / (2 * np.pi), 1 - t / np.pi], -1)
    pos[0], pos[-1] = [0, 0, 1], [0, 0, -1]  # exact poles
    uv[[0, -1], :, 0] += 0.5 / seg  # a pole vertex sits mid-segment in uv
    g = np.arange((rings + 1) * (seg + 1)).reshape(rings + 1, seg + 1)
    a, b, c, d = g[:-1, :-1], g[:-1, 1:], g[1:, :-1], g[1:, 1:]
    quads = [np.stack([a, c, d], -1)[1:-1], np.stack([a, d, b], -1)[1:-1]]
    caps = [np.stack([a[0], c[0], d[0]], -1), np.stack([a[-1], c[-1], b[-1]], -1)]
    tris = np.concatenate([q.reshape(-1, 3) for q in quads + caps])
    pos, uv = pos.reshape(-1, 3), uv.reshape(-1, 2)
    return Mesh(pos, tris, normals=pos, uvs=uv, name="uv_sphere")


def mirrored_plane(n: int = 12) -> Mesh:
    """A bumpy grid whose left half reuses the right half's uvs mirrored (u = |x|)."""
    x, y = np.meshgrid(np.linspace(-1, 1, 2 * n + 1), np.linspace(0, 1, n + 1))
    z = 0.1 * np.sin(3 * x) * np.cos(2 * y)
    pos = np.stack([x, y, z], -1).reshape(-1, 3)
    nrm = np.stack(
        [
            -0.3 * np.cos(3 * x) * np.cos(2 * y),
            0.2 * np.sin(3 * x) * np.sin(2 * y),
            np.ones_like(x),
        ],
        -1,
    ).reshape(-1, 3)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    uv = np.stack([np.abs(x), y], -1).reshape(-1, 2)
    g = np.arange(pos.shape[0]).reshape(x.shape)
    a, b, c, d = g[:-1, :-1], g[:-1, 1:], g[1:, :-1], g[1:, 1:]
    tris = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).reshape(-1, 3)
    return Mesh(pos, tris, normals=nrm, uvs=uv, name="mirrored")


def degenerate_uv_sphere() -> Mesh:
    """The sphere with zero-uv-area triangles (collapsed, collinear, chains) and degenerate faces."""
    m = uv_sphere(24, 12)
    rng = np.random.default_rng(7)
    idx = m.indices.copy()
    pick = rng.choice(len(idx), 60, replace=False)
    pos, nrm, uv = [m.positions], [m.normals], [m.uvs.copy()]
    base = m.n_vertices
    for k, f in enumerate(pick):  # own copies of the corners, so only this face loses its uv area
        corners = idx[f]
        pos.append(m.positions[corners])
        nrm.append(m.normals[corners])
        u = m.uvs[corners].copy()
        u[:] = u[0] if k % 3 else u[0] + np.outer([0, 1, 2], [0.01, 0.02])  # point or a line
        uv.append(u)
        idx[f] = base + 3 * k + np.arange(3)
    strip = np.setdiff1d(np.arange(100, 130), pick)  # neighbours sharing collapsed uvs: chains
    uv[0][idx[strip].ravel()] = uv[0][idx[strip[0], 0]]
    degen = np.array([[0, 0, 5], [7, 8, 8], [40, 41, 40]])  # repeated vertex: no area at all
    mesh = Mesh(
        np.concatenate(pos),
        np.concatenate([idx, degen]),
        normals=np.concatenate(nrm),
        uvs=np.concatenate(uv),
        name="degenerate",
    )
    return mesh


def hourglass(k: int) -> Mesh:
    """Two cones (k triangles each) sharing their apex: one vertex with two closed fans."""
    ring = np.linspace(0, 2 * np.pi, k, endpoint=False)
    pos = [[0.0, 0.0, 0.0]]
    tris = []
    for z in (1.0, -1.0):
        base = len(pos)
        pos += [[np.cos(a), np.sin(a), z] for a in ring]
        for i in range(k):
            a, b = base + i, base + (i + 1) % k
            tris.append([0, a, b] if z > 0 else [0, b, a])
    pos = np.array(pos)
    return Mesh(pos, np.array(tris), normals=pos + [0, 0, 0.5], uvs=pos[:, :2] * 0.4 + 0.5)


def _gltf_uv(mesh: Mesh) -> np.ndarray:
    return np.column_stack([mesh.uvs[:, 0], 1 - mesh.uvs[:, 1]])


def _assert_matches_reference(pos, nrm, uv, idx) -> dict[str, float]:
    ours = corner_tangents(pos, nrm, uv, idx)
    ref, _ = reference_corner_tangents(pos, nrm, uv, idx)
    stats = compare(ours, ref)
    assert stats["mean"] <= 0.1 and stats["p99"] <= 1.0 and stats["same_w"] >= 0.999, stats
    return stats


@pytest.mark.parametrize("name", REFERENCE_FILES)
def test_reference_files_match_wasm_mikktspace(data_dir, name):
    for prim in load_gltf_primitives(data_dir / "gltf-reference" / name):
        _assert_matches_reference(prim["positions"], prim["normals"], prim["uvs"], prim["indices"])


@pytest.mark.parametrize("make", [uv_sphere, mirrored_plane, degenerate_uv_sphere])
def test_procedural_meshes_match_wasm_mikktspace(make):
    m = make()
    stats = _assert_matches_reference(m.positions, m.normals, _gltf_uv(m), m.indices)
    assert stats["max"] < 0.01  # every corner, degenerate cases included


@pytest.mark.parametrize("k", [7, 50])
def test_bowtie_vertex_fans_match_wasm_mikktspace(k):
    """The apex has two closed fans (two groups); k=50 is past the fast walk's fan size."""
    m = hourglass(k)
    stats = _assert_matches_reference(m.positions, m.normals, _gltf_uv(m), m.indices)
    assert stats["max"] < 0.01


@pytest.mark.parametrize("make", [uv_sphere, mirrored_plane, degenerate_uv_sphere, hourglass])
def test_fan_walk_and_general_component_search_agree(make, monkeypatch):
    """The vectorised fan walk is a shortcut: the general search alone gives the same corners."""
    from texprep.geometry import _mikk_groups

    m = make(7) if make is hourglass else make()
    args = (m.positions, m.normals, _gltf_uv(m), m.indices)
    fast = corner_tangents(*args)
    monkeypatch.setattr(_mikk_groups, "WALK_MAX", 0)
    np.testing.assert_array_equal(corner_tangents(*args), fast)


def test_naive_accumulation_is_not_mikktspace(data_dir):
    """Why the port exists: summing raw per-face dP/du per vertex is far off on this sphere."""
    prim = load_gltf_primitives(
        data_dir / "gltf-reference" / "blender_io_01_textured_sphere" / "01_textured_sphere.gltf"
    )[0]
    pos, uv, idx = prim["positions"], prim["uvs"], prim["indices"]
    p, t = pos[idx], uv[idx]
    d1, d2, t1, t2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    face_t = t2[:, 1:2] * d1 - t1[:, 1:2] * d2
    acc = np.zeros_like(pos)
    np.add.at(acc, idx.ravel(), np.repeat(face_t, 3, axis=0))
    ref, _ = reference_corner_tangents(pos, prim["normals"], uv, idx)
    assert np.percentile(angle_deg(acc[idx], ref), 99) > 45
    assert compare(corner_tangents(pos, prim["normals"], uv, idx), ref)["p99"] < 1e-3


def test_welding_by_value_unindexed_input_gives_the_same_corners():
    m = uv_sphere(12, 6)
    flat = m.indices.ravel()
    indexed = corner_tangents(m.positions, m.normals, _gltf_uv(m), m.indices)
    unwelded = corner_tangents(
        m.positions[flat], m.normals[flat], _gltf_uv(m)[flat], np.arange(flat.size).reshape(-1, 3)
    )
    np.testing.assert_allclose(unwelded, indexed, atol=1e-12)
    # without welding every corner would see only its own face: the result would differ
    face_only = np.stack(
        [corner_tangents(m.positions, m.normals, _gltf_uv(m), f[None])[0] for f in m.indices[:40]]
    )
    assert angle_deg(face_only, indexed[:40]).max() > 1.0


def uv_derivatives(m: Mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per face dP/du, dP/dv of the (bottom-left) uv map by solving [e1 e2] = [dP/du dP/dv] D,
    and where the face has uv area; an expectation that owes nothing to MikkTSpace's code."""
    p, t = m.positions[m.indices], m.uvs[m.indices]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    has_area = np.abs(det) > 1e-9
    inv = (1.0 / np.where(has_area, det, 1.0))[:, None]
    dpdu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    dpdv = (e2 * d1[:, :1] - e1 * d2[:, :1]) * inv
    return dpdu, dpdv, has_area


@pytest.mark.parametrize("make", [uv_sphere, mirrored_plane, degenerate_uv_sphere])
def test_compute_tangents_invariants(make):
    m = make()
    out, vmap = compute_tangents_with_map(m)
    t = out.tangents
    np.testing.assert_allclose(np.linalg.norm(t[:, :3], axis=1), 1.0, atol=1e-9)
    assert set(np.unique(t[:, 3])) <= {-1.0, 1.0}
    np.testing.assert_array_equal(out.positions, m.positions[vmap])
    np.testing.assert_array_equal(out.uvs, m.uvs[vmap])
    np.testing.assert_array_equal(vmap[out.indices], m.indices)  # same faces, same corners
    dpdu, dpdv, has_area = uv_derivatives(out)
    corner_t, n = out.tangents[out.indices][has_area], out.normals[out.indices][has_area]
    tan, w = corner_t[..., :3], corner_t[..., 3]
    # orthogonal to the normal wherever the uvs have area
    assert np.abs(np.einsum("fci,fci->fc", tan, n)).max() < 1e-5
    # the tangent points along +u: the face's dP/du, measured from the uv map, projected on the plane
    du = dpdu[has_area][:, None, :]
    du = du - np.einsum("fci,fci->fc", np.broadcast_to(du, n.shape), n)[..., None] * n
    cos = np.einsum("fci,fci->fc", tan, du / np.linalg.norm(du, axis=-1, keepdims=True))
    assert cos.min() > 0.5 and np.percentile(cos, 99) > 0.99
    # glTF handedness: bitangent = cross(N, T) * w points along +v, so w = sign det[dP/du, dP/dv, N]
    dv = np.broadcast_to(dpdv[has_area][:, None, :], n.shape)
    want = np.sign(np.einsum("fci,fci->fc", np.cross(n, np.broadcast_to(du, n.shape)), dv))
    np.testing.assert_array_equal(w, want)


def test_mirrored_uvs_split_the_seam_vertices_and_nothing_else():
    m = mirrored_plane(12)
    out, vmap = compute_tangents_with_map(m)
    counts = np.bincount(vmap, minlength=m.n_vertices)
    on_mirror = np.isclose(m.positions[:, 0], 0.0)
    assert np.all(counts[on_mirror] == 2) and np.all(counts[~on_mirror] == 1)
    at = out.tangents
    w = at[:, 3]
    left = out.positions[:, 0] < -1e-9
    right = out.positions[:, 0] > 1e-9
    assert np.all(w[left] == -w[right][0]) and len(np.unique(w[right])) == 1
    # right half: u = x, v = y, N ~ +z, so T ~ +x and B = cross(N, T) * w = +y needs w = +1
    assert np.all(w[right] == 1.0) and np.all(w[left] == -1.0)
    assert np.all(at[right, 0] > 0.9) and np.all(at[left, 0] < -0.9)  # +u is +x right, -x left


def test_seam_split_sphere_keeps_its_vertices():
    m = uv_sphere()
    out, vmap = compute_tangents_with_map(m)
    np.testing.assert_array_equal(vmap, np.arange(m.n_vertices))
    np.testing.assert_array_equal(out.indices, m.indices)


@pytest.mark.parametrize("name", REFERENCE_FILES[:2])
def test_blender_tangents_agree_and_fix_the_sign_convention(data_dir, name):
    """Blender wrote these TANGENTs (MikkTSpace on quads): ~1.4 deg apart, same w everywhere."""
    prim = load_gltf_primitives(data_dir / "gltf-reference" / name)[0]
    uv_obj = np.column_stack([prim["uvs"][:, 0], 1 - prim["uvs"][:, 1]])
    m = Mesh(prim["positions"], prim["indices"], normals=prim["normals"], uvs=uv_obj)
    out = compute_tangents(m)
    ours, blender = out.tangents[out.indices], prim["tangents"][prim["indices"]]
    stats = compare(ours, blender)
    assert stats["mean"] < 2.0 and stats["p99"] < 10.0, stats
    assert stats["same_w"] >= 0.999, stats
    raw = corner_tangents(prim["positions"], prim["normals"], prim["uvs"], prim["indices"])
    assert compare(raw, blender)["same_w"] < 0.1  # the raw sign (on glTF uvs) is the wrong one


def test_missing_attributes_raise_input_error():
    m = uv_sphere(8, 4)
    with pytest.raises(InputError, match="normals"):
        compute_tangents(m.replace(normals=None))
    with pytest.raises(InputError, match="uvs"):
        compute_tangents(m.replace(uvs=None))


def test_empty_mesh():
    m = Mesh(
        np.zeros((0, 3)), np.zeros((0, 3), int), normals=np.zeros((0, 3)), uvs=np.zeros((0, 2))
    )
    assert corner_tangents(m.positions, m.normals, m.uvs, m.indices).shape == (0, 3, 4)
    assert compute_tangents(m).tangents.shape == (0, 4)


def test_unused_vertex_gets_a_unit_placeholder():
    m = uv_sphere(8, 4)
    extra = m.replace(
        positions=np.r_[m.positions, [[5.0, 0, 0]]],
        normals=np.r_[m.normals, [[1.0, 0, 0]]],
        uvs=np.r_[m.uvs, [[0.5, 0.5]]],
    )
    out = compute_tangents(extra)
    assert out.n_vertices == extra.n_vertices
    np.testing.assert_allclose(out.tangents[-1], [0, 1, 0, 1], atol=1e-12)


@pytest.mark.parametrize("make", [uv_sphere, mirrored_plane, degenerate_uv_sphere, hourglass])
def test_threaded_path_gives_the_same_corners(make, monkeypatch):
    """Large meshes weld and pair edges on a second thread: the result is the same, bit for bit
    (degenerate_uv_sphere has position-degenerate faces, so the pairing is redone)."""
    from texprep.geometry import _mikk_core

    m = make(7) if make is hourglass else make()
    args = (m.positions, m.normals, _gltf_uv(m), m.indices)
    monkeypatch.setattr(_mikk_core, "THREAD_MIN_FACES", 1 << 62)
    single, single_src = _mikk_core.mikk_corners(*args)
    single_out, single_map = compute_tangents_with_map(m)
    monkeypatch.setattr(_mikk_core, "THREAD_MIN_FACES", 0)
    threaded, threaded_src = _mikk_core.mikk_corners(*args)
    threaded_out, threaded_map = compute_tangents_with_map(m)
    np.testing.assert_array_equal(threaded, single)
    np.testing.assert_array_equal(threaded_src, single_src)
    np.testing.assert_array_equal(threaded_map, single_map)
    np.testing.assert_array_equal(threaded_out.tangents, single_out.tangents)
    np.testing.assert_array_equal(threaded_out.indices, single_out.indices)


def test_a_split_carries_every_per_vertex_field(data_dir):
    """compute_tangents on an unwrapped mesh (seam map, second UV set) that splits vertices:
    uvs1 and source_vertex follow the vertex map like positions do (they raised before)."""
    import texprep
    from texprep.geometry.io import load_mesh
    from texprep.unwrap_job import unwrap

    mesh = unwrap(load_mesh(data_dir / "models" / "max-planck.obj"), "spherical", tangents=False).mesh
    assert mesh.source_vertex is not None
    mesh = mesh.replace(uvs1=mesh.uvs[:, ::-1].copy())
    out, vmap = compute_tangents_with_map(mesh)
    assert out.n_vertices > mesh.n_vertices  # the spherical seam splits some
    assert np.array_equal(out.source_vertex, mesh.source_vertex[vmap])
    assert np.array_equal(out.uvs1, mesh.uvs1[vmap]) and np.array_equal(out.uvs, mesh.uvs[vmap])
    assert texprep.compute_tangents(mesh).n_vertices == out.n_vertices
