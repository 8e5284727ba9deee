"""A Python package a test module needs: under CI its absence fails (the test extra installs it),
elsewhere the module is skipped, as tests/node_tools.py does for the npm tools."""

from __future__ import annotations

import os
from types import ModuleType

import pytest


def require_package(name: str) -> ModuleType:
    """The imported package ``name``; fail (CI) or skip (local) when it is not installed."""
    if os.environ.get("CI"):
        try:
            return __import__(name)
        except ImportError as exc:
            pytest.fail(f"{name} is missing ({exc}): pip install -e '.[test]'", pytrace=False)
    return pytest.importorskip(name)
