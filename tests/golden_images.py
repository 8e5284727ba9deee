"""Golden-image comparison shared by the render tests: tests/golden/NAME.png within RMS and max.

Tolerances are 8-bit values. On failure a 4x diff image and the new picture are written to the
test's tmp folder and their path is in the failure message. Re-baseline after a deliberate
change (look at the new pictures first): ``TEXPREP_REBASELINE=1 .venv/bin/pytest tests/test_render_golden.py
tests/test_render_ci.py``, which rewrites the PNGs and tests/golden/golden.json (the GL renderer).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

GOLDEN = Path(__file__).parent / "golden"
RMS_MAX, ABS_MAX = 1.5, 48  # multisampled silhouette edges may move by a sample between drivers


def compare_golden(name: str, image: np.ndarray, tmp_path: Path, *, rms_max: float = RMS_MAX,
                   abs_max: float = ABS_MAX) -> float:
    """Fail unless ``image`` matches tests/golden/NAME.png; returns the RMS difference."""
    from texprep.render import gl

    path = GOLDEN / f"{name}.png"
    record_path = GOLDEN / "golden.json"
    if os.environ.get("TEXPREP_REBASELINE"):
        Image.fromarray(np.asarray(image)).save(path)
        record = json.loads(record_path.read_text()) if record_path.exists() else {}
        record[name] = {"renderer": gl.renderer(), "rms_max": rms_max, "abs_max": abs_max}
        record_path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    want = np.asarray(Image.open(path).convert("RGB")).astype(float)
    got = np.asarray(image).astype(float)
    if got.shape != want.shape:
        pytest.fail(f"{name}: picture is {got.shape}, golden {want.shape}")
    diff = np.abs(got - want)
    rms = float(np.sqrt((diff ** 2).mean()))
    if rms > rms_max or diff.max() > abs_max:
        out = tmp_path / f"{name}.diff.png"
        Image.fromarray(np.clip(diff * 4, 0, 255).astype(np.uint8)).save(out)
        Image.fromarray(np.asarray(image)).save(tmp_path / f"{name}.got.png")
        made = json.loads(record_path.read_text()).get(name, {}).get("renderer")
        pytest.fail(f"{name}: RMS {rms:.2f} (max {rms_max}), max {diff.max():.0f} (max {abs_max}); diff at {out}; "
                    f"golden from {made}, now {gl.renderer()}")
    return rms
