"""The shortcuts of the tangent port give what its general paths give, bit for bit.

The reference comparison (test_tangents.py) bounds the angles; these tests pin the exact bytes
where one input can take two routes: the weld (distinct rows or not), the edge pairing (packed
sort or argsort), the split (candidates from the groups or from every corner's key).
"""

from __future__ import annotations

import numpy as np
import pytest
from mikk_reference import load_gltf_primitives
from test_tangents import hourglass, mirrored_plane, uv_sphere

from texprep.geometry import _mikk_core, _mikk_groups
from texprep.geometry._mikk_tri import weld_ids
from texprep.geometry.io import load_mesh
from texprep.geometry.tangents import compute_tangents_with_map, corner_tangents
from texprep.types import Mesh
from texprep.unwrap_job import unwrap


def _row_unique_ids(rows: np.ndarray) -> np.ndarray:
    """Index of the first row with the same float32 bytes (after -0.0 -> +0.0), by np.unique."""
    rows = np.ascontiguousarray(rows, np.float32) + np.float32(0.0)
    void = rows.view(np.dtype((np.void, 4 * rows.shape[1]))).ravel()
    _, first, inv = np.unique(void, return_index=True, return_inverse=True)
    return first[inv]


def test_weld_ids_are_first_equal_rows():
    rng = np.random.default_rng(7)
    pool = rng.integers(-3, 4, (400, 8)).astype(np.float32) / 2
    rows = pool[rng.integers(0, len(pool), 5000)]  # many repeats
    rows[::17] = -rows[::17] * 0  # signed zeros weld with +0.0
    rows[5::97] = np.nan  # equal NaN bytes weld too (as the row-unique does)
    ids = weld_ids(rows.T)
    np.testing.assert_array_equal(ids, _row_unique_ids(rows))
    assert len(np.unique(ids)) < len(rows) / 2  # the repeats were found
    distinct = rng.standard_normal((3000, 8)).astype(np.float32)
    np.testing.assert_array_equal(weld_ids(distinct.T), np.arange(len(distinct)))


def _meshes(data_dir) -> list[Mesh]:
    helmet = load_gltf_primitives(data_dir / "gltf-reference" / "DamagedHelmet.glb")[0]
    planck = unwrap(load_mesh(data_dir / "models" / "max-planck.obj"), "spherical", tangents=False)
    return [
        uv_sphere(),
        mirrored_plane(),
        hourglass(7),
        Mesh(helmet["positions"], helmet["indices"], normals=helmet["normals"], uvs=helmet["uvs"], name="helmet"),
        planck.mesh.replace(uvs1=None, source_vertex=None, tangents=None),
    ]


def test_split_from_groups_equals_split_from_keys(data_dir):
    """A copy of vertex 0 that no face uses makes the weld non-trivial, so the split is found
    from every corner's key instead of from the groups: the same vertices, tangents, indices."""
    from_groups, split = [], {}
    for mesh in _meshes(data_dir):
        uv = np.column_stack([mesh.uvs[:, 0], 1 - mesh.uvs[:, 1]])
        from_groups.append(_mikk_core.mikk_stages(mesh.positions, mesh.normals, uv, mesh.indices)[3] is not None)
        extra = mesh.replace(
            positions=np.r_[mesh.positions, mesh.positions[:1]],
            normals=np.r_[mesh.normals, mesh.normals[:1]],
            uvs=np.r_[mesh.uvs, mesh.uvs[:1]],
        )
        uv_x = np.column_stack([extra.uvs[:, 0], 1 - extra.uvs[:, 1]])
        assert _mikk_core.mikk_stages(extra.positions, extra.normals, uv_x, extra.indices)[3] is None
        out, vmap = compute_tangents_with_map(mesh)
        out_x, vmap_x = compute_tangents_with_map(extra)
        split[mesh.name] = out.n_vertices - mesh.n_vertices
        np.testing.assert_array_equal(out_x.indices, out.indices)
        np.testing.assert_array_equal(vmap_x[:-1], vmap)
        np.testing.assert_array_equal(out_x.tangents[:-1], out.tangents)
        assert vmap_x[-1] == mesh.n_vertices  # the unused copy keeps one vertex
    assert sum(from_groups) >= 4, from_groups  # the helmet repeats vertices: keys both ways
    assert split["mirrored"] > 0, split  # its mirror line splits


@pytest.mark.parametrize("make", [uv_sphere, mirrored_plane, hourglass])
def test_packed_edge_sort_equals_argsort(make, monkeypatch):
    m = make(7) if make is hourglass else make()
    cw = np.asarray(m.indices)
    packed = _mikk_groups.corner_links(cw, None)
    monkeypatch.setattr(_mikk_groups, "PACK_BITS", 0)
    general = _mikk_groups.corner_links(cw, None)
    assert len(packed[0]) > 0
    for a, b in zip(packed, general, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("bad", [-1, 10**6])
def test_face_index_out_of_range_raises(bad):
    m = uv_sphere()
    idx = np.array(m.indices)
    idx[3, 1] = bad
    with pytest.raises(IndexError, match="face indices"):
        corner_tangents(m.positions, m.normals, m.uvs, idx)
