"""Orbit camera about the asset's centre, named views, and the matrices the shaders take.

The asset is centred on its bounding-box centre and scaled to a unit bounding sphere before
drawing, so a camera at ``distance`` = fit_distance(fov) frames it whatever its size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from texprep.errors import InputError

# name -> (azimuth, elevation) in degrees; azimuth 0 looks from +z at the origin, 90 from +x
VIEWS = {
    "front": (0.0, 0.0), "back": (180.0, 0.0), "right": (90.0, 0.0), "left": (-90.0, 0.0),
    "top": (0.0, 90.0), "bottom": (0.0, -90.0), "three-quarter": (45.0, 25.0),
}


@dataclass(frozen=True)
class Camera:
    """Azimuth and elevation in degrees, distance in unit-sphere radii (None: fit), fov in degrees."""

    azimuth: float = 45.0
    elevation: float = 25.0
    distance: float | None = None
    fov: float = 35.0

    def __post_init__(self) -> None:
        if not 1.0 <= self.fov <= 150.0:
            raise InputError(f"fov must lie in [1, 150] degrees, got {self.fov}")
        if not (math.isfinite(self.azimuth) and -90.0 <= self.elevation <= 90.0):
            raise InputError(f"azimuth must be finite and elevation lie in [-90, 90] degrees, got {self.azimuth}, {self.elevation}")
        if self.distance is not None and not self.distance > 1.0:
            raise InputError(f"distance must exceed 1 (the asset's radius), got {self.distance}")

    @classmethod
    def view(cls, name: str, fov: float = 35.0) -> Camera:
        if name not in VIEWS:
            raise InputError(f"unknown view {name!r}; choose from {', '.join(VIEWS)}")
        az, el = VIEWS[name]
        return cls(az, el, None, fov)

    def eye(self) -> np.ndarray:
        d = self.distance or 1.08 / math.sin(math.radians(self.fov) / 2)  # the sphere fits, with margin
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        return d * np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])

    def matrices(self, aspect: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(view, projection) as float64 4x4, OpenGL conventions."""
        eye = self.eye()
        fwd = -eye / np.linalg.norm(eye)
        up = np.array([0.0, 1.0, 0.0])
        if abs(fwd @ up) > 0.999:  # straight down or up: screen up is -z (top) or +z (bottom)
            up = np.array([0.0, 0.0, -1.0 if fwd[1] < 0 else 1.0])
        right = np.cross(fwd, up)
        right /= np.linalg.norm(right)
        true_up = np.cross(right, fwd)
        view = np.eye(4)
        view[0, :3], view[1, :3], view[2, :3] = right, true_up, -fwd
        view[:3, 3] = -view[:3, :3] @ eye
        dist = float(np.linalg.norm(eye))
        near, far = max(dist - 1.5, 1e-3), dist + 1.5
        f = 1.0 / math.tan(math.radians(self.fov) / 2)
        proj = np.zeros((4, 4))
        proj[0, 0], proj[1, 1] = f / aspect, f
        proj[2, 2], proj[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
        proj[3, 2] = -1.0
        return view, proj


def fit_unit_sphere(positions: np.ndarray) -> tuple[np.ndarray, float]:
    """(centre, scale): ``(p - centre) * scale`` lies in the unit sphere (bounding-box centre)."""
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(positions - centre, axis=1).max()) if len(positions) else 1.0
    return centre, 1.0 / radius if radius > 0 else 1.0
