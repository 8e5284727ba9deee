"""Texture distortion metrics: per-face Jacobians, summary statistics, charts and seams."""

from texprep.metrics.distortion import (
    FaceDistortion,
    face_distortion,
    measure,
    measure_layout,
    weighted_percentile,
)

__all__ = ["FaceDistortion", "face_distortion", "measure", "measure_layout", "weighted_percentile"]
