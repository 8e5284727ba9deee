"""Golden images: a fixed scene rendered and compared with tests/golden/*.png within tolerances.

Tolerances per image (8-bit values): RMS <= 1.5 and max <= 48 (multisampled silhouette edges may
move by a sample between drivers). On failure a diff image is written beside the test's tmp
folder and its path is printed (tests/golden_images.py). Re-baseline (after a deliberate change,
look at the pictures): ``TEXPREP_REBASELINE=1 .venv/bin/pytest tests/test_render_golden.py``,
which rewrites the PNGs and tests/golden/golden.json (the GL renderer string they came from).
"""

from __future__ import annotations

import pytest
from golden_images import compare_golden

from texprep.geometry.layout import apply_layout
from texprep.geometry.tangents import compute_tangents
from texprep.geometry.unwrap import project
from texprep.render.camera import Camera
from texprep.render.env import sky_environment
from texprep.render.scene import RenderOptions, render
from texprep.samples.models import torus
from texprep.samples.packs import write_sample_pack
from texprep.uv_options import uv_options


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    from texprep.ingest import ingest_pack

    work = tmp_path_factory.mktemp("golden")
    write_sample_pack(work / "raw", normal="dx", size=128)
    pack = ingest_pack(work / "raw", work / "pack", tile_size_m=0.5)
    mesh = torus()
    mesh = compute_tangents(apply_layout(mesh, project(mesh, uv_options("cylindrical", tile_size=0.5))))
    from texprep.types import Asset

    return Asset(mesh, pack), work


CASES = {"torus_pbr": "pbr", "torus_checker": "checker", "torus_stretch": "stretch"}


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden_image(scene, name, tmp_path):
    asset, work = scene
    frame = render(asset, sky_environment(256), RenderOptions(mode=CASES[name], size=160, camera=Camera.view("three-quarter")),
                   cache_dir=work / "ibl")
    compare_golden(name, frame.image, tmp_path)
    got = frame.image.astype(float)
    # the picture is a picture: the torus covers part of it and varies
    assert got.std() > 10
