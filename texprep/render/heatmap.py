"""Per-face heat-map colours of the report's metrics on one fixed scale per metric.

The scale is the same for every method and model, so two pictures compare by colour alone:
L2 stretch over [1, 2], K over [1, 3], log area over [-1, 1] (viridis; log area diverging).
"""

from __future__ import annotations

import numpy as np

from texprep.types import Mesh

SCALES = {"stretch": (1.0, 2.0, "viridis", "L2 stretch"), "angle": (1.0, 3.0, "viridis", "K (angle)"),
          "area": (-1.0, 1.0, "coolwarm", "log area")}


def face_values(mesh: Mesh, metric: str, texel_aspect: float = 1.0) -> np.ndarray:
    """The per-face value of ``metric`` (texprep.metrics.distortion.face_distortion)."""
    from texprep.metrics.distortion import face_distortion

    fd = face_distortion(mesh.positions, mesh.indices, mesh.uvs, texel_aspect)
    return {"stretch": fd.stretch, "angle": fd.K, "area": fd.log_area}[metric]


def colors(values: np.ndarray, metric: str) -> np.ndarray:
    """(F, 3) sRGB colours in [0, 1] of ``values`` on the metric's fixed scale."""
    from matplotlib import colormaps

    lo, hi, cmap, _ = SCALES[metric]
    t = np.clip((np.asarray(values, float) - lo) / (hi - lo), 0, 1)
    return colormaps[cmap](t)[:, :3].astype(np.float32)


def face_colors(mesh: Mesh, metric: str, texel_aspect: float = 1.0) -> np.ndarray:
    return colors(face_values(mesh, metric, texel_aspect), metric)


def with_colorbar(image: np.ndarray, metric: str) -> np.ndarray:
    """``image`` with a vertical colour bar and its end values at the right edge."""
    from PIL import Image, ImageDraw

    lo, hi, _, label = SCALES[metric]
    h, w = image.shape[:2]
    bar_w, pad = max(w // 32, 6), max(w // 64, 3)
    top, bottom = h // 8, h - h // 8
    ramp = colors(np.linspace(hi, lo, bottom - top), metric)
    out = np.array(image, copy=True)
    x0 = w - bar_w - pad
    out[top:bottom, x0:x0 + bar_w] = (ramp[:, None, :] * 255 + 0.5).astype(np.uint8)
    pic = Image.fromarray(out)
    draw = ImageDraw.Draw(pic)
    for text, y in ((f"{hi:g}", top - 12), (f"{lo:g}", bottom + 1), (label, 2)):
        tw = draw.textlength(text)
        draw.text((max(w - tw - pad, 0), max(y, 0)), text, fill=(255, 255, 255))
    return np.asarray(pic)
