"""Every command of README.md's "## Commands" section runs as written (issue #7)."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = "../shared/data"  # how the README spells the test data, relative to the repo root


def readme_commands() -> list[str]:
    """The command lines of the section's first code block, comments removed."""
    section = (REPO / "README.md").read_text().split("## Commands", 1)[1].split("\n## ", 1)[0]
    block = section.split("```", 2)[1]
    lines = [ln.split("  #", 1)[0].strip() for ln in block.splitlines()[1:]]
    return [ln for ln in lines if ln and not ln.startswith("#")]


def _commands() -> list[str]:
    """The names of texprep's registered commands."""
    from typer.main import get_command

    from texprep.cli.app import app

    return list(get_command(app).commands)


def test_the_section_lists_every_command():
    cmds = readme_commands()
    assert cmds[0] == "texprep demo"  # the rest may use its output
    assert {shlex.split(c)[1] for c in cmds} == set(_commands()) - {"view"}  # every command but the server
    assert all(c.startswith("texprep ") for c in cmds)


def test_every_readme_command_runs_from_a_fresh_checkout(data_dir, tmp_path):
    for cmd in readme_commands():
        # a recipe is named relative to the repository root, like the test data
        args = [str(REPO / a) if a.startswith("pipelines/") else a.replace(DATA, str(data_dir)) for a in shlex.split(cmd)[1:]]
        res = subprocess.run([sys.executable, "-m", "texprep", *args], cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, f"{cmd}\n{res.stdout}\n{res.stderr}"
        out = args[args.index("-o") + 1] if "-o" in args else "texprep-demo"
        assert (tmp_path / out).exists(), cmd
    report = json.loads((tmp_path / "out" / "report" / "report.json").read_text())
    assert report["summary"]["failed"] == 0 and report["options"]["pack"]["name"]
    runs = {name: json.loads((tmp_path / "out" / name / "run.json").read_text()) for name in ("packs", "models")}
    assert all(c["status"] == "ok" for r in runs.values() for c in r["cells"])
    assert len(runs["packs"]["cells"]) == len([p for p in (data_dir / "textures").iterdir() if p.is_dir()])
