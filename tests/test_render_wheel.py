"""WHEEL TEST (slow, ~30 s): the shaders ship inside the wheel and a fresh install renders.

Builds the wheel with ``pip wheel --no-deps`` (setuptools comes from pip's build isolation),
installs it without dependencies into a fresh venv under tmp_path whose only other path is
this venv's site-packages (for numpy, moderngl, ...; its .pth files, the editable install of
texprep among them, are not processed), then renders a frame outside the source tree.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHADERS = sorted(p.name for p in (REPO / "shaders").glob("*.glsl"))
VIEW_STATIC = sorted(p.name for p in (REPO / "texprep" / "view" / "static").iterdir())

SCRIPT = """
import sys, numpy as np, texprep
from texprep.render import gl
from texprep.render.scene import RenderOptions, render
from texprep.render.env import sky_environment
from texprep.samples.models import torus
assert "{site}" in texprep.__file__, texprep.__file__
f = render(torus(), sky_environment(64), RenderOptions(size=48), cache_dir="{cache}")
print(f.image.std(), gl.renderer())
"""


@pytest.mark.slow
def test_wheel_ships_the_shaders_and_a_fresh_install_renders(tmp_path):
    wheels = tmp_path / "wheels"
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(REPO)],
                         capture_output=True, text=True, timeout=300)
    if res.returncode != 0 and "Could not find a version" in res.stderr + res.stdout:
        msg = "pip cannot fetch setuptools for the isolated build (offline, empty cache)"
        if os.environ.get("CI"):  # CI installs from the registry: a skip there would hide a broken wheel
            pytest.fail(msg)
        pytest.skip(msg)
    assert res.returncode == 0, res.stderr
    (wheel,) = wheels.glob("texprep-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert SHADERS and all(f"texprep/shaders/{s}" in names for s in SHADERS), names
    assert all(f"texprep/view/static/{s}" in names for s in VIEW_STATIC), names  # texprep view's page
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    here = next(p for p in sys.path if p.endswith("site-packages") and Path(p, "numpy").exists())
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                   check=True, timeout=300)
    (site / "zz_deps.pth").write_text(here + "\n")  # dependencies only: read after the wheel's files
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the wheel's files, not a checkout's
    res = subprocess.run([str(py), "-c", SCRIPT.format(site=str(site), cache=str(tmp_path / "ibl"))],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr
    std, renderer = res.stdout.split(" ", 1)
    assert float(std) > 5 and renderer.strip()
