"""The sRGB transfer function (IEC 61966-2-1), one copy for every stage that converts."""

from __future__ import annotations

import functools

import numpy as np


def srgb_decode(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] -> linear light."""
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear light -> sRGB-encoded values in [0, 1] (clipped to [0, 1] first)."""
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


@functools.cache
def _decode_table() -> np.ndarray:
    return srgb_decode(np.arange(256, dtype=np.float64) / 255.0).astype(np.float32)


def srgb_decode_u8(image: np.ndarray) -> np.ndarray:
    """uint8 sRGB -> float32 linear light (a 256-entry table)."""
    return _decode_table()[image]
