"""Web textures: resized in linear light (sRGB), as vectors (normal maps), as stored (data maps)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from texprep.web.textures import encode_image, target_size


def png(px: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(px).save(out, "PNG")
    return out.getvalue()


def decoded(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), np.float64)


def checker(size: int = 64) -> np.ndarray:
    y, x = np.mgrid[:size, :size]
    on = ((x + y) % 2 == 0)[..., None]
    return np.where(on, 255, 0).astype(np.uint8).repeat(3, axis=2)


def test_srgb_maps_average_in_linear_light():
    # black/white pixels average to linear 0.5: sRGB 188, not the 128 of averaging the bytes
    data, mime, before, after = encode_image(png(checker()), "srgb", "png", 80, None, 16)
    assert mime == "image/png" and before == (64, 64) and after == (16, 16)
    mean = decoded(data)[2:-2, 2:-2].mean()
    assert 183 <= mean <= 193


def test_data_maps_average_as_stored():
    data, *_ = encode_image(png(checker()), "linear", "png", 80, None, 16)
    assert 123 <= decoded(data)[2:-2, 2:-2].mean() <= 133


def test_normal_maps_stay_unit_vectors():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(64, 64, 3))
    n[..., 2] = np.abs(n[..., 2]) + 0.5
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    px = np.rint((n * 0.5 + 0.5) * 255).astype(np.uint8)
    data, *_ = encode_image(png(px), "normal", "png", 80, None, 32)
    v = decoded(data) / 255 * 2 - 1
    length = np.linalg.norm(v, axis=2)
    assert np.abs(length - 1).max() < 0.02  # renormalised after filtering (a plain average shrinks them)


@pytest.mark.parametrize("size,limit,want", [((4096, 4096), 2048, (2048, 2048)), ((3000, 1500), 2048, (2048, 1024)),
                                             ((1000, 1000), 2048, (1000, 1000)), ((3000, 3000), 1000, (512, 512))])
def test_resized_sides_are_powers_of_two_within_the_limit(size, limit, want):
    assert target_size(size, limit) == want


def test_lossless_normal_maps_are_exact():
    rng = np.random.default_rng(4)
    px = rng.integers(0, 256, size=(32, 32, 3), dtype=np.uint8)
    data, mime, *_ = encode_image(png(px), "normal", "webp", 80, None, None)
    assert mime == "image/webp" and np.array_equal(decoded(data), px.astype(np.float64))
