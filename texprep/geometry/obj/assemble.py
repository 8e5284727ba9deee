"""The OBJ mesh from checked corner indices: fan triangulation, one vertex per distinct corner.

A corner is one output vertex per distinct (v, vt, vn) triple, so UV and normal seams stay
split as trimesh splits them; unreferenced v lines are dropped. Both readers end here.
"""

from __future__ import annotations

import numpy as np

from texprep.geometry.obj.grammar import ObjMesh
from texprep.geometry.rows import unique


def assemble(pos, vt, vn, idx, k, lines, names, line_no) -> ObjMesh:
    """The ObjMesh of checked 0-based corner indices ``idx`` = [v, vt or None, vn or None]
    (emptied here, so each is freed once used): ``k`` corners on each f line (``lines``: their
    line indices, or a function making them), fan-triangulated; ``names`` and ``line_no`` map
    each triangle's line to its names and its 1-based file line."""
    v_idx, vt_idx, vn_idx = idx
    idx.clear()
    n_tri = k - 2
    if bool((k == k[0]).all()):
        kk = int(k[0])
        face_of = np.repeat(np.arange(len(k)), kk - 2) if kk > 3 else None  # None: triangles
        fan = np.array([[0, i, i + 1] for i in range(1, kk - 1)])  # (kk - 2, 3)
        tri_corners = None  # triangles only: corners 3t, 3t + 1, 3t + 2 (no gather)
        if kk > 3:
            tri_corners = ((np.arange(len(k)) * kk)[:, None, None] + fan).reshape(-1, 3)
    else:
        face_of = np.repeat(np.arange(len(k)), n_tri)
        corner0 = np.concatenate([[0], np.cumsum(k)[:-1]])
        step = np.arange(len(face_of)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
        c0 = corner0[face_of]
        tri_corners = np.stack([c0, c0 + step, c0 + step + 1], axis=1)
    if vt_idx is None and vn_idx is None:
        # unreferenced v lines are dropped (as trimesh does), the rest keep their order
        used = np.zeros(len(pos), bool)
        used[v_idx] = True
        positions, uvs, normals = (pos if used.all() else pos[used]), None, None
        tris = (np.cumsum(used) - 1)[_corners(v_idx, tri_corners)]
    else:
        has_uv, has_normal = vt_idx is not None, vn_idx is not None
        idx = [v_idx, vt_idx, vn_idx]
        del v_idx, vt_idx, vn_idx  # _distinct_corners frees each once it is done with it
        corner_vertex, inverse = _distinct_corners(idx, len(pos))
        positions = _take(pos, corner_vertex[:, 0])
        uvs = _take(vt, corner_vertex[:, 1]) if has_uv else None
        normals = _take(vn, corner_vertex[:, 2]) if has_normal else None
        del corner_vertex
        tris = _corners(inverse, tri_corners)
    lines = lines() if callable(lines) else lines  # made only now: not held with the corners
    tri_line = lines if face_of is None else lines[face_of]
    mats, face_mat, groups, face_group, libs = names(tri_line)
    return ObjMesh(
        positions=positions,
        faces=tris,
        uvs=uvs,
        normals=normals,
        face_line=line_no(tri_line),
        face_material=face_mat,
        face_group=face_group,
        materials=mats,
        groups=groups,
        mtllibs=libs,
    )


def _take(values: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``values[rows]``; ``values`` itself (no copy) when ``rows`` is 0, 1, ..., len - 1."""
    if len(rows) == len(values) and np.array_equal(rows, np.arange(len(values))):
        return values
    return values[rows]


def _corners(per_corner: np.ndarray, tri_corners: np.ndarray | None) -> np.ndarray:
    """(T, 3) values of each triangle's corners; None: the corners are already in triangles."""
    if tri_corners is not None:
        return per_corner[tri_corners]
    if per_corner.base is None and per_corner.flags.c_contiguous:
        per_corner.shape = (-1, 3)  # in place: an array of its own, which Mesh need not copy
        return per_corner
    return per_corner.reshape(-1, 3)


def _distinct_corners(idx: list, n_pos: int) -> tuple[np.ndarray, np.ndarray]:
    """(distinct (v, vt, vn) rows sorted by v, inverse) of the columns ``idx`` = [v, vt or
    None, vn or None], emptied as they are used; no sort when each v has one vt / vn."""
    v = idx[0]
    used = np.zeros(n_pos, bool)
    used[v] = True
    seen = []
    for a in idx[1:]:
        if a is None:
            seen.append(np.zeros(n_pos, np.int64))
            continue
        if a is v or np.array_equal(a, v):  # 'f 1/1/1 ...': the same index, one value per v
            seen.append(np.arange(n_pos))
            continue
        first = np.zeros(n_pos, np.int64)
        first[v] = a  # the last write wins; if any corner disagrees, v has two values
        if not (first[v] == a).all():
            key = np.stack([v, *(np.zeros_like(v) if c is None else c for c in idx[1:])], axis=1)
            idx.clear()
            del v, a, first, seen
            return _unique_rows(key)
        seen.append(first)
    idx.clear()  # no seams: one output vertex per used v, in v order
    a = None  # the last column: freed before the inverse is made
    keep = np.flatnonzero(used)
    every = bool(used.all())
    remap = None if every else np.cumsum(used) - 1
    del used
    rows = np.column_stack([keep, seen[0][keep], seen[1][keep]])
    return rows, v.astype(np.int64) if every else remap[v]  # every v used: v is the inverse


def _unique_rows(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct rows, inverse) of a non-negative int (C, 3) array, fast for big meshes."""
    key = key.astype(np.int64, copy=False)  # int32 columns: the packed key needs 64 bits
    span = key.max(axis=0) + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0**62:
        flat = (key[:, 0] * span[1] + key[:, 1]) * span[2] + key[:, 2]
        del key
        uniq, _, inverse = unique(flat, consume=True)
        rows = np.stack([uniq // (span[1] * span[2]), uniq // span[2] % span[1], uniq % span[2]], 1)
        return rows, inverse
    rows, inverse = np.unique(key, axis=0, return_inverse=True)
    return rows, inverse.reshape(-1)
