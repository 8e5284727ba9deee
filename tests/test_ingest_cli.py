"""`texprep ingest` through typer's CliRunner: summary line, --json, no-op re-run, --help."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from texprep.cli import app
from texprep.samples import write_sample_pack


def test_cli_ingest_json_and_rerun(tmp_path):
    pack = write_sample_pack(tmp_path / "p")
    out = tmp_path / "o"
    runner = CliRunner()
    r = runner.invoke(app, ["ingest", str(pack), "-o", str(out), "--json", "--tile-size-m", "1.5"])
    assert r.exit_code == 0, r.output
    manifest = json.loads(r.stdout)
    assert manifest == json.loads((out / "material.json").read_text())
    assert manifest["tile_size_m"] == 1.5 and manifest["maps"]["normal"]["source_convention"] == "dx"
    r2 = runner.invoke(app, ["ingest", str(pack), "-o", str(out), "--tile-size-m", "1.5"])
    assert r2.exit_code == 0 and r2.stdout.startswith("up to date: sample_tiles 256x256")
    assert len(r2.stdout.strip().splitlines()) == 1
    r3 = runner.invoke(app, ["ingest", str(pack), "-o", str(out), "--force"])
    assert r3.exit_code == 0 and r3.stdout.startswith("ingested: sample_tiles")


def test_cli_bad_option_value(tmp_path):
    pack = write_sample_pack(tmp_path / "p")
    r = CliRunner().invoke(app, ["ingest", str(pack), "-o", str(tmp_path / "o"), "--normal-convention", "up"])
    assert r.exit_code == 2 and "--normal-convention must be one of 'gl', 'dx'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_cli_help_has_example():
    r = CliRunner().invoke(app, ["ingest", "--help"])
    assert r.exit_code == 0 and "texprep ingest" in r.stdout and "Example" in r.stdout
