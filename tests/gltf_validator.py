"""Run the official Khronos glTF-Validator (tools/node/validate.mjs) from tests.

Policy: every glb a test writes must have 0 errors and 0 warnings. A test may tolerate a
warning only by naming it (``allowed_warnings=``), and only codes in ALLOWED_WARNINGS, the
documented catalogue below, can be named. Infos and hints never fail a test.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from node_tools import require_node_module

# code -> why a test may accept it (never accepted unless the test names it)
ALLOWED_WARNINGS: dict[str, str] = {
    # a normal map on a mesh the caller gave no tangents: valid glTF, the viewer derives
    # MikkTSpace itself; the pipeline normally computes tangents (geometry/tangents.py)
    "MESH_PRIMITIVE_GENERATED_TANGENT_SPACE": "normal map on a mesh without TANGENT",
    # third-party files only (reference assets): their PNG/JPEG carries colour metadata
    # (iCCP/cHRM/gAMA); our gather strips those chunks, so our own glbs never raise it
    "IMAGE_FEATURES_UNSUPPORTED": "third-party image with colour-space metadata",
}
THIRD_PARTY_WARNINGS = ("IMAGE_FEATURES_UNSUPPORTED",)

TIMEOUT_S = 120


def validate_many(paths: Iterable[str | Path]) -> list[dict[str, Any]]:
    """Validator reports for several files in one node process (start-up is the cost)."""
    files = [str(Path(p).resolve()) for p in paths]
    node_dir = require_node_module("gltf-validator")
    proc = subprocess.run(
        ["node", str(node_dir / "validate.mjs"), *files],
        cwd=node_dir,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"validate.mjs failed ({proc.returncode}): {proc.stderr.strip()}")
    out = json.loads(proc.stdout)
    return out if len(files) > 1 else [out]


def validate(path: str | Path) -> dict[str, Any]:
    """The validator's JSON report for one .glb/.gltf file."""
    return validate_many([path])[0]


def problems(report: dict[str, Any], allowed_warnings: Iterable[str] = ()) -> list[dict[str, Any]]:
    """Errors plus warnings whose code is not allowed (severity 0 = error, 1 = warning)."""
    allowed = set(allowed_warnings)
    unknown = allowed - set(ALLOWED_WARNINGS)
    if unknown:
        raise ValueError(f"warnings {sorted(unknown)} are not in the ALLOWED_WARNINGS catalogue")
    return [
        m
        for m in report["issues"]["messages"]
        if m["severity"] == 0 or (m["severity"] == 1 and m["code"] not in allowed)
    ]


def assert_valid(path: str | Path, allowed_warnings: Iterable[str] = ()) -> dict[str, Any]:
    """Validate ``path``: fail on any error or any warning not allowed; return the report."""
    report = validate(path)
    bad = problems(report, allowed_warnings)
    assert report["issues"]["numErrors"] == 0 and not bad, (
        f"{path}: glTF-Validator found {len(bad)} problem(s):\n"
        + json.dumps(report["issues"]["messages"][:20], indent=1)
    )
    return report
