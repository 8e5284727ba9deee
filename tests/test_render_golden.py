"""Golden images: a fixed scene rendered and compared with tests/golden/*.png within tolerances.

Tolerances per image (8-bit values): RMS <= 1.5 and max <= 48 (multisampled silhouette edges may
move by a sample between drivers). On failure a diff image is written beside the test's tmp
folder and its path is printed. Re-baseline (after a deliberate change, look at the pictures):

    TEXPREP_REBASELINE=1 .venv/bin/pytest tests/test_render_golden.py

which rewrites the PNGs and tests/golden/golden.json (the GL renderer string they came from).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from texprep.geometry.layout import apply_layout
from texprep.geometry.tangents import compute_tangents
from texprep.geometry.unwrap import UnwrapOptions, project
from texprep.render import gl
from texprep.render.camera import Camera
from texprep.render.env import sky_environment
from texprep.render.scene import RenderOptions, render
from texprep.samples.models import torus
from texprep.samples.packs import write_sample_pack

GOLDEN = Path(__file__).parent / "golden"
RMS_MAX, ABS_MAX = 1.5, 48


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    from texprep.ingest import ingest_pack

    work = tmp_path_factory.mktemp("golden")
    write_sample_pack(work / "raw", normal="dx", size=128)
    pack = ingest_pack(work / "raw", work / "pack", tile_size_m=0.5)
    mesh = torus()
    mesh = compute_tangents(apply_layout(mesh, project(mesh, UnwrapOptions("cylindrical", tile_size=0.5))))
    from texprep.types import Asset

    return Asset(mesh, pack), work


CASES = {"torus_pbr": "pbr", "torus_checker": "checker", "torus_stretch": "stretch"}


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden_image(scene, name, tmp_path):
    asset, work = scene
    frame = render(asset, sky_environment(256), RenderOptions(mode=CASES[name], size=160, camera=Camera.view("three-quarter")),
                   cache_dir=work / "ibl")
    path = GOLDEN / f"{name}.png"
    if os.environ.get("TEXPREP_REBASELINE"):
        Image.fromarray(frame.image).save(path)
        record = json.loads((GOLDEN / "golden.json").read_text()) if (GOLDEN / "golden.json").exists() else {}
        record[name] = {"renderer": gl.renderer(), "rms_max": RMS_MAX, "abs_max": ABS_MAX}
        (GOLDEN / "golden.json").write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    want = np.asarray(Image.open(path).convert("RGB")).astype(float)
    got = frame.image.astype(float)
    diff = np.abs(got - want)
    rms = float(np.sqrt((diff ** 2).mean()))
    if rms > RMS_MAX or diff.max() > ABS_MAX:
        out = tmp_path / f"{name}.diff.png"
        Image.fromarray(np.clip(diff * 4, 0, 255).astype(np.uint8)).save(out)
        Image.fromarray(frame.image).save(tmp_path / f"{name}.got.png")
        pytest.fail(f"{name}: RMS {rms:.2f} (max {RMS_MAX}), max {diff.max():.0f} (max {ABS_MAX}); diff at {out}; "
                    f"golden from {json.loads((GOLDEN / 'golden.json').read_text())[name]['renderer']}, now {gl.renderer()}")
    # the picture is a picture: the torus covers part of it and varies
    assert got.std() > 10
