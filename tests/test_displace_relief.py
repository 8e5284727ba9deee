"""The displacement scale is checked before any vertex moves: within float32 (the glb's) and at
most MAX_RELIEF model sizes (issue 22, B22: 1e300 printed numpy warnings, ±1e30 baked "RMS inf")."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

from texprep.errors import InputError
from texprep.geometry import displace
from texprep.geometry.subdivide import weld
from texprep.stages.bake import MAX_SCALE, DisplaceOptions
from texprep.types import Mesh


def _square(size: float = 2.0) -> Mesh:
    pos = np.array([[0, 0, 0], [size, 0, 0], [size, size, 0], [0, size, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    return Mesh(positions=pos, indices=np.array([[0, 1, 2], [0, 2, 3]]), uvs=uv, name="square")


@pytest.mark.parametrize("scale", [1e300, 1e30, -1e30, float("inf"), float("nan")])
def test_a_scale_past_float32_is_refused_by_the_options(scale):
    with pytest.raises(InputError, match="scale must be a finite number of model units below"):
        DisplaceOptions(scale=scale)
    assert DisplaceOptions(scale=MAX_SCALE / 10).scale == MAX_SCALE / 10


def test_a_scale_far_larger_than_the_model_is_refused_before_any_vertex_moves():
    s = weld(_square(2.0))  # diagonal 2.83: at most 28.3 model units of relief
    height = displace.HeightMap(np.linspace(0, 1, 64).reshape(8, 8), 16)
    ok = displace.displace(s, height, 50.0, 0.5)  # reach 25
    assert np.isfinite(ok.positions).all() and np.abs(ok.offset).max() <= 25.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not one numpy RuntimeWarning on the way
        with pytest.raises(InputError, match=r"scale 1e\+29 moves vertices up to 5e\+28 model units"):
            displace.displace(s, height, 1e29, 0.5)
        with pytest.raises(InputError, match="times the model's size"):
            displace.check_relief(s.positions, -60.0, 0.5, "m.obj")
    with pytest.raises(InputError, match="out of float32 range"):
        displace.check_relief(s.positions * 1e33, 1.0, 0.5)


@pytest.mark.slow
@pytest.mark.parametrize("scale", ["1e300", "1e30", "-1e30", "1000"])
def test_bake_refuses_an_absurd_scale_in_one_line(data_dir, tmp_path, scale):
    out = tmp_path / "b.glb"
    res = subprocess.run([sys.executable, "-m", "texprep", "bake", str(data_dir / "models" / "suzanne.obj"),
                          "--pack", str(data_dir / "textures" / "metal_plate"), "--method", "spherical",
                          "--subdivide", "1", "--displacement-scale", scale, "-o", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "--displacement-scale" in res.stderr, res.stderr
    assert "RuntimeWarning" not in res.stderr and not out.exists()
