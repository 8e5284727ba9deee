"""Run the reference node tools (tools/node) from tests; under CI a missing tool fails."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

NODE_DIR = Path(__file__).resolve().parents[1] / "tools" / "node"


def require_node_module(name: str) -> Path:
    """Path of tools/node; fail (CI) or skip (local) when node or the npm package is missing."""
    ok = shutil.which("node") and (NODE_DIR / "node_modules" / name).is_dir()
    if not ok:
        msg = f"node package {name!r} missing: run 'npm ci --prefix tools/node'"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    return NODE_DIR
