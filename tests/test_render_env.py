"""Environments and their lighting: loading, SH of a constant, the on-disk cache by content."""

from __future__ import annotations

import numpy as np
import pytest

from texprep.errors import InputError
from texprep.render import env as envmod


def test_sh_of_a_uniform_environment_gives_irradiance_pi():
    sh = envmod.sh9(envmod.uniform_environment((2.0, 2.0, 2.0), size=128))
    assert sh[0] * 0.886227 == pytest.approx([2 * np.pi] * 3, rel=1e-3)  # E = c4 L00 = pi L
    assert np.abs(sh[1:4]).max() < 1e-6  # no direction is favoured


@pytest.mark.slow
def test_lighting_is_cached_on_disk_by_content(tmp_path):
    sky = envmod.sky_environment(128)
    first = envmod.lighting(sky, tmp_path)
    files = list(tmp_path.glob("ibl-*.npz"))
    assert len(files) == 1
    again = envmod.lighting(sky, tmp_path)
    assert all(np.array_equal(a, b) for a, b in zip(first.specular, again.specular, strict=True))
    # rougher levels are blurrier: the sun's peak falls level by level
    peaks = [s.max() for s in first.specular]
    assert all(a >= b for a, b in zip(peaks, peaks[1:], strict=False)) and peaks[0] > 5 * peaks[-1]
    # another environment is another entry
    envmod.lighting(envmod.uniform_environment(), tmp_path)
    assert len(list(tmp_path.glob("ibl-*.npz"))) == 2
    # the split-sum table: at roughness 0 and N.V = 1 the scale is 1 and the bias 0
    assert first.lut[0, -1, :2] == pytest.approx([1.0, 0.0], abs=0.02)


def test_real_hdr_loads_as_an_equirectangular_map(data_dir):
    e = envmod.load_environment(data_dir / "envmaps" / "venice_sunset_1k.hdr")
    h, w, c = e.pixels.shape
    assert (w, h, c) == (1024, 512, 3) and e.pixels.max() > 1.0  # HDR: brighter than white


def test_bad_environments_are_one_line_errors(tmp_path):
    with pytest.raises(InputError, match="no such environment"):
        envmod.load_environment(tmp_path / "none.hdr")
    bad = tmp_path / "broken.hdr"
    bad.write_bytes(b"#?RADIANCE\nnot really\n")
    with pytest.raises(InputError) as info:
        envmod.load_environment(bad)
    assert "broken.hdr" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("names", envmod.FACE_NAMES)
def test_cubemap_faces_land_in_their_directions(tmp_path, names):
    from PIL import Image

    axes = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    for i, n in enumerate(names):
        Image.fromarray(np.full((16, 16, 3), 40 * (i + 1), np.uint8)).save(tmp_path / f"{n}.png")
    e = envmod.load_environment(tmp_path)
    h, w = e.pixels.shape[:2]
    for i, axis in enumerate(axes):
        r, c = envmod.pixel_of(np.asarray(axis, float) + 1e-3, h, w)
        want = (40 * (i + 1) / 255) ** 2.2
        assert e.pixels[r, c, 0] == pytest.approx(want, rel=1e-3), names[i]


def test_real_cubemap_is_continuous_across_faces(data_dir):
    e = envmod.load_environment(data_dir / "envmaps" / "yokohama")
    h, w = e.pixels.shape[:2]
    assert w == 2 * h
    # the horizon row crosses four faces: neighbouring columns differ little even at face edges
    row = e.pixels[h // 2 + h // 8]
    jumps = np.abs(np.diff(row, axis=0)).max(axis=1)
    cols = [int(w * f) for f in (0.125, 0.375, 0.625, 0.875)]  # the face edges at azimuths of 45 deg
    assert max(jumps[c - 1:c + 1].max() for c in cols) < 10 * np.median(jumps) + 0.05


def test_a_folder_without_six_faces_is_one_line(tmp_path):
    (tmp_path / "posx.png").write_bytes(b"")
    with pytest.raises(InputError, match="six faces"):
        envmod.load_environment(tmp_path)


def _hdr(path, pixels):
    import OpenImageIO as oiio

    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.FLOAT))
    out.write_image(np.ascontiguousarray(pixels, np.float32))
    out.close()
    return path


@pytest.mark.slow
@pytest.mark.parametrize("shape", [(1, 1), (1, 2), (2, 3)])
def test_a_tiny_environment_is_a_valid_one_and_renders(tmp_path, shape):
    # issue 22 B11: a 1x1 map (a uniform environment) failed as "internal: ValueError"
    from render_scenes import sphere

    from texprep.render.scene import RenderOptions, render

    path = _hdr(tmp_path / "tiny.hdr", np.full((*shape, 3), 0.5, np.float32))
    e = envmod.load_environment(path)
    assert e.pixels.shape[0] >= 2 and e.pixels.shape[1] >= 4 and np.allclose(e.pixels, 0.5)
    opts = RenderOptions(size=48)
    got = render(sphere(3), e, opts, cache_dir=tmp_path).image.astype(int)
    want = render(sphere(3), envmod.uniform_environment((0.5, 0.5, 0.5)), opts, cache_dir=tmp_path).image.astype(int)
    assert np.abs(got - want).max() <= 3  # the same constant radiance, whatever the map's size
