"""Shared fixtures: real data from TEXPREP_DATA (fail, not skip, under CI) and node tools."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# the suite's own cache (bake keeps ingested packs there): never the user's, never shared by runs
_CACHE = tempfile.mkdtemp(prefix="texprep-test-cache-")
os.environ["XDG_CACHE_HOME"] = _CACHE
atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)


def data_root() -> Path | None:
    """The real test data: only where TEXPREP_DATA says (no path beside the checkout is assumed)."""
    value = os.environ.get("TEXPREP_DATA")
    return Path(value).resolve() if value else None


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    # a test on real data is slow by definition: `pytest -m "not slow"` runs on embedded assets only
    for item in items:
        if "data_dir" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def data_dir() -> Path:
    root = data_root()
    if root is None or not (root / "SOURCES.md").exists():
        msg = f"test data not found at {root} (set TEXPREP_DATA)" if root else "TEXPREP_DATA is not set"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    return root


@pytest.fixture
def isolated_children(monkeypatch):
    """Every texprep.isolate child started (the module it imports ahead of its call), and what to
    do to each as it starts: ``action["signal"]`` sent to it, only to ``action["module"]``'s if set."""
    from texprep import isolate

    real = isolate.subprocess.Popen
    started: list[str] = []
    action = {"signal": None, "module": None}

    def popen(*args, **kwargs):
        proc = real(*args, **kwargs)
        started.append(args[0][-1])
        if action["signal"] is not None and action["module"] in (None, args[0][-1]):
            os.kill(proc.pid, action["signal"])
        return proc

    monkeypatch.setattr(isolate.subprocess, "Popen", popen)
    return started, action
