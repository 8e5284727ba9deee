"""`texprep demo` runs every stage on procedural assets; its .glb files pass the validator."""

import json
import subprocess
import sys

from gltf_validator import problems, validate_many


def test_demo_runs_end_to_end_and_every_glb_is_valid(tmp_path):
    out = tmp_path / "demo"
    res = subprocess.run(
        [sys.executable, "-m", "texprep", "demo", "-o", str(out), "--json"],
        capture_output=True, text=True, timeout=300,
    )
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    manifest = json.loads((out / "sample-pack" / "material.json").read_text())
    assert {"albedo", "normal", "arm"} <= set(manifest["maps"])
    rows = summary["results"]
    assert len(rows) == 12 and not [r for r in rows if "error" in r]
    reports = validate_many([r["glb"] for r in rows])
    for r, rep in zip(rows, reports, strict=True):
        assert problems(rep) == [], (r["glb"], problems(rep))
    # the point of the tool: on the elongated bust, a real unwrap beats the naive sphere
    by = {(r["model"], r["method"]): r for r in rows}
    assert by[("bust", "atlas")]["l2_stretch"] < by[("bust", "cylindrical")]["l2_stretch"] < by[("bust", "spherical")]["l2_stretch"]
