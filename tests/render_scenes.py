"""Small analytic scenes for the renderer tests: a sphere, a plane grid, point-like environments."""

from __future__ import annotations

import numpy as np
import trimesh

from texprep.render.env import Environment, directions
from texprep.types import Mesh


def sphere(subdivisions: int = 5) -> Mesh:
    """A unit icosphere at the origin with exact normals (the position itself)."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    p = np.asarray(s.vertices, float)
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return Mesh(p, np.asarray(s.faces, np.int64), normals=p.copy(), name="sphere")


def plane(n: int = 21, uv=lambda x, y: np.stack([x, y], 1)) -> Mesh:
    """A square [-1, 1]² in z = 0 facing +z, n x n vertices (a column at x = 0 when n is odd)."""
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    pos = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    q = np.arange(n * n).reshape(n, n)
    a, b, c, d = q[:-1, :-1].ravel(), q[:-1, 1:].ravel(), q[1:, 1:].ravel(), q[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    normals = np.tile([0.0, 0.0, 1.0], (n * n, 1))
    return Mesh(pos, faces, normals=normals, uvs=uv(pos[:, 0], pos[:, 1]), name="plane")


def blob_environment(direction, width: int = 512, sharpness: float = 400.0) -> Environment:
    """Black everywhere but one bright Gaussian spot around ``direction``."""
    d0 = np.asarray(direction, float)
    d0 /= np.linalg.norm(d0)
    d = directions(width // 2, width)
    px = 50.0 * np.exp(-sharpness * (1 - d @ d0))[..., None] * np.ones(3)
    return Environment(px.astype(np.float32), "blob")


def to_linear(img: np.ndarray) -> np.ndarray:
    c = img.astype(np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
