"""The CLI surface: every command has --help with an example; errors are one line, exit 2."""

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from texprep.cli import app

COMMANDS = ["demo", "ingest", "unwrap", "report", "bake", "render", "run"]
runner = CliRunner()


def test_top_level_help_lists_every_command():
    res = runner.invoke(app, ["--help"])
    assert res.exit_code == 0
    for cmd in COMMANDS:
        assert cmd in res.output


@pytest.mark.parametrize("cmd", COMMANDS)
def test_every_command_has_help_with_an_example(cmd):
    res = runner.invoke(app, [cmd, "--help"], terminal_width=120)
    assert res.exit_code == 0, res.output
    assert "Example" in res.output and f"texprep {cmd}" in res.output


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "texprep", *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_missing_model_is_one_line_exit_2_no_traceback(tmp_path):
    res = _run("unwrap", str(tmp_path / "nope.obj"), "-o", str(tmp_path / "out.glb"))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "nope.obj" in lines[0]
    assert not (tmp_path / "out.glb").exists()


def test_debug_flag_shows_the_traceback(tmp_path):
    res = _run("--debug", "unwrap", str(tmp_path / "nope.obj"))
    assert res.returncode != 0 and "Traceback" in res.stderr


def test_bad_option_value_is_exit_2(tmp_path):
    (tmp_path / "t.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    res = _run("unwrap", str(tmp_path / "t.obj"), "--method", "planar")
    assert res.returncode == 2 and "unknown UV method" in res.stderr and "Traceback" not in res.stderr


def test_file_names_with_colon_words_print_as_they_are(tmp_path, data_dir):
    """rich would turn ":fire:" into an emoji: the summary and the error name the user's file."""
    import shutil

    model = tmp_path / "a:fire:b.obj"
    shutil.copy(data_dir / "models/suzanne.obj", model)
    res = _run("unwrap", str(model), "--method", "box", "-o", str(tmp_path / "x:smile:.glb"))
    assert res.returncode == 0, res.stderr
    assert "a:fire:b.obj" in res.stdout and "x:smile:.glb" in res.stdout
    res = _run("unwrap", str(tmp_path / "no:fire:.obj"), "-o", str(tmp_path / "y.glb"))
    assert res.returncode == 2 and "no:fire:.obj" in res.stderr
