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


def data_root() -> Path:
    return Path(os.environ.get("TEXPREP_DATA", REPO.parent / "shared" / "data")).resolve()


@pytest.fixture(scope="session")
def data_dir() -> Path:
    root = data_root()
    if not (root / "SOURCES.md").exists():
        msg = f"test data not found at {root} (set TEXPREP_DATA)"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    return root
