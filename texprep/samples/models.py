"""Procedural demo models (deterministic, Y up, outward counter-clockwise faces)."""

from __future__ import annotations

import numpy as np

from texprep.geometry.normals import smooth_normals
from texprep.types import Mesh

# trimesh.creation builds along +Z; this turns +Z into +Y (glTF up)
_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

# bust profile (radius, height): shoulders, neck, chin, skull; ends on the axis at both poles
_BUST_PROFILE = np.array(
    [
        [0.00, 0.00], [0.30, 0.00], [0.42, 0.04], [0.45, 0.12], [0.40, 0.22], [0.24, 0.30],
        [0.13, 0.36], [0.12, 0.46], [0.16, 0.54], [0.21, 0.62], [0.24, 0.74], [0.24, 0.86],
        [0.21, 0.96], [0.14, 1.03], [0.00, 1.06],
    ]
)  # fmt: skip


def _mesh(positions: np.ndarray, faces: np.ndarray, name: str) -> Mesh:
    positions = np.asarray(positions, np.float64)
    faces = np.asarray(faces, np.int64)
    return Mesh(positions, faces, normals=smooth_normals(positions, faces), name=name)


def revolve(profile: np.ndarray, sections: int = 64, name: str = "revolved") -> Mesh:
    """Closed surface of revolution about +Y of a (radius, height) profile from pole to pole.

    The first and last profile points must lie on the axis (radius 0); they become single
    pole vertices, so the mesh is watertight with no degenerate faces.
    """
    prof = np.asarray(profile, np.float64)
    if prof[0, 0] != 0 or prof[-1, 0] != 0 or len(prof) < 3:
        raise ValueError("profile must start and end on the axis (radius 0)")
    ring = prof[1:-1]
    n_ring, s = len(ring), sections
    phi = 2.0 * np.pi * np.arange(s) / s
    # longitude 0 at +Z, increasing towards +X
    xs = ring[:, :1] * np.sin(phi)[None, :]
    zs = ring[:, :1] * np.cos(phi)[None, :]
    ys = np.broadcast_to(ring[:, 1:2], xs.shape)
    pos = np.concatenate(
        [
            [[0.0, prof[0, 1], 0.0]],
            np.stack([xs, ys, zs], -1).reshape(-1, 3),
            [[0.0, prof[-1, 1], 0.0]],
        ]
    )
    top = len(pos) - 1
    j = np.arange(s)
    jn = (j + 1) % s
    vid = 1 + np.arange(n_ring)[:, None] * s + j[None, :]  # (ring, section)
    vnext = 1 + np.arange(n_ring)[:, None] * s + jn[None, :]
    bottom = np.stack([np.zeros(s, np.int64), vnext[0], vid[0]], 1)
    quads_a = np.stack([vid[:-1], vnext[:-1], vnext[1:]], -1).reshape(-1, 3)
    quads_b = np.stack([vid[:-1], vnext[1:], vid[1:]], -1).reshape(-1, 3)
    cap = np.stack([vid[-1], vnext[-1], np.full(s, top)], 1)
    faces = np.concatenate([bottom, quads_a, quads_b, cap])
    return _mesh(pos, faces, name)


def bust(sections: int = 96) -> Mesh:
    """A bust-like elongated shape (shoulders, neck, head), 1.06 tall, slightly flattened."""
    m = revolve(_BUST_PROFILE, sections, name="bust")
    pos = m.positions * np.array([1.0, 1.0, 0.8])  # a bust is shallower front to back than wide
    return _mesh(pos, m.indices, "bust")


def torus(major: float = 1.0, minor: float = 0.35, sections: int = 64, rings: int = 32) -> Mesh:
    """A torus around +Y."""
    import trimesh

    t = trimesh.creation.torus(major, minor, major_sections=sections, minor_sections=rings)
    return _mesh(t.vertices @ _Z_TO_Y.T, t.faces, "torus")


def cylinder(radius: float = 0.5, height: float = 2.0, sections: int = 64) -> Mesh:
    """A closed cylinder along +Y, centred on the origin."""
    import trimesh

    t = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    return _mesh(t.vertices @ _Z_TO_Y.T, t.faces, "cylinder")


def capsule(radius: float = 0.4, height: float = 1.2, count: tuple[int, int] = (64, 64)) -> Mesh:
    """A capsule along +Y: a cylinder of the given height with hemispherical ends."""
    import trimesh

    t = trimesh.creation.capsule(height=height, radius=radius, count=list(count))
    return _mesh(t.vertices @ _Z_TO_Y.T, t.faces, "capsule")


MODELS = {"bust": bust, "torus": torus, "cylinder": cylinder, "capsule": capsule}
