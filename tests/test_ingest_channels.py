"""ARM packing/splitting, DirectX->OpenGL, resampling, and the convention guess."""

from __future__ import annotations

import numpy as np
import pytest

from texprep.ingest import dx_to_gl, pack_arm, split_arm
from texprep.ingest.channels import guess_convention, resample, to_uint8, to_uint16
from texprep.samples import gl_normal, sample_height


def test_pack_split_roundtrip_and_defaults():
    rng = np.random.default_rng(1)
    ao, rough, metal = (rng.integers(0, 256, (32, 48), dtype=np.uint8) for _ in range(3))
    arm = pack_arm(ao, rough, metal)
    assert arm.shape == (32, 48, 3) and arm.dtype == np.uint8
    parts = split_arm(arm)
    assert np.array_equal(parts["ao"], ao) and np.array_equal(parts["roughness"], rough)
    assert np.array_equal(parts["metalness"], metal)
    only_rough = pack_arm(None, rough, None)
    assert (only_rough[..., 0] == 255).all() and (only_rough[..., 2] == 0).all()
    with pytest.raises(ValueError):
        pack_arm(None, None, None)


def test_pack_resamples_to_largest_and_converts_16bit():
    small = np.full((16, 16), 100, np.uint8)
    big16 = np.full((64, 32, 1), 65535, np.uint16)  # (H, W, C), 16-bit
    arm = pack_arm(small, big16, None)
    assert arm.shape == (64, 32, 3)
    assert (arm[..., 0] == 100).all() and (arm[..., 1] == 255).all()


def test_bit_depth_moves_are_exact_where_they_can_be():
    v8 = np.arange(256, dtype=np.uint8)
    assert np.array_equal(to_uint8(to_uint16(v8)), v8)
    assert to_uint16(v8)[-1] == 65535 and to_uint8(np.array([32767], np.uint16))[0] == 127


def test_resample_keeps_range_and_dtype():
    a = np.array([[0, 100], [200, 255]], np.uint8)
    up = resample(a, 8, 6)
    assert up.shape == (6, 8) and up.dtype == np.uint8
    assert up.min() >= 0 and up.max() <= 255 and up[0, 0] == 0 and up[-1, -1] == 255
    down = resample(np.full((64, 64), 7, np.uint16), 16, 16)
    assert down.dtype == np.uint16 and (down == 7).all()


def test_dx_to_gl_flips_only_green():
    n = np.random.default_rng(2).integers(0, 256, (8, 8, 3), dtype=np.uint8)
    g = dx_to_gl(n)
    assert np.array_equal(g[..., 1], 255 - n[..., 1])
    assert np.array_equal(g[..., [0, 2]], n[..., [0, 2]])
    assert np.array_equal(dx_to_gl(g), n)
    n16 = n.astype(np.uint16) * 257
    assert np.array_equal(dx_to_gl(n16)[..., 1], 65535 - n16[..., 1])


def test_guess_convention_from_height():
    h = sample_height(128)
    gl = gl_normal(h)
    assert guess_convention(gl, h) == "gl"
    assert guess_convention(dx_to_gl(gl), h) == "dx"
    assert guess_convention(gl, np.zeros_like(h)) is None
