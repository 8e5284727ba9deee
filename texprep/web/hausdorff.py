"""Symmetric Hausdorff distance between two triangle meshes, by sampling (docs/web.md, "LODs").

d(A -> B) = max over sample points a of A of min over triangles t of B of |a - t|, with the
exact point-triangle distance (Ericson, Real-Time Collision Detection 5.1.5) to the K triangles
of B whose centroids are nearest a (scipy cKDTree); samples are A's vertices and face centroids. H = max(d(A -> B), d(B -> A)). The candidates
make it an upper bound of the sampled distance (a farther true-closest triangle can only be
missed, never invented); the sampling makes it a lower bound of the continuous one.
"""

from __future__ import annotations

import numpy as np

K_CANDIDATES = 8
BARYCENTRIC = np.array([[1 / 3, 1 / 3, 1 / 3]])  # each face's centroid (and every vertex)


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distances from points p (n, 3) to triangles (a, b, c) (n, 3) each, row by row."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        q = a + ab * v_in[:, None] + ac * w_in[:, None]  # inside the face
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [
        (d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (d6 >= 0) & (d5 <= d6),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0), (vb <= 0) & (d2 >= 0) & (d6 <= 0),
        (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0),
    ]
    points = [a, b, c, a + ab * t_ab[:, None], a + ac * t_ac[:, None], b + (c - b) * t_bc[:, None]]
    done = np.zeros(len(p), bool)
    for region, pt in zip(regions, points, strict=True):
        pick = region & ~done
        q[pick] = pt[pick]
        done |= pick
    q[~np.isfinite(q).all(axis=1)] = a[~np.isfinite(q).all(axis=1)]  # degenerate triangle: a corner
    return np.linalg.norm(p - q, axis=1)


def samples(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = positions[faces]
    inner = np.einsum("kj,fjd->fkd", BARYCENTRIC, tri).reshape(-1, 3)
    return np.concatenate([positions[np.unique(faces)], inner])


def one_sided(points: np.ndarray, positions: np.ndarray, faces: np.ndarray) -> float:
    """max over ``points`` of the distance to the mesh (positions, faces)."""
    from scipy.spatial import cKDTree

    tri = positions[faces]
    tree = cKDTree(tri.mean(axis=1))
    k = min(K_CANDIDATES, len(faces))
    _, near = tree.query(points, k=k)
    near = near.reshape(len(points), k)
    best = np.full(len(points), np.inf)
    for j in range(k):
        t = tri[near[:, j]]
        best = np.minimum(best, _closest_on_triangles(points, t[:, 0], t[:, 1], t[:, 2]))
    return float(best.max()) if len(best) else 0.0


def hausdorff(pa: np.ndarray, fa: np.ndarray, pb: np.ndarray, fb: np.ndarray) -> float:
    """Symmetric sampled Hausdorff distance between meshes A and B (same units as the positions)."""
    pa, pb = np.asarray(pa, np.float64), np.asarray(pb, np.float64)
    return max(one_sided(samples(pa, fa), pb, fb), one_sided(samples(pb, fb), pa, fa))
