"""The README's quick start and .ci/run must not drift apart."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _quickstart_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    block = text.split("## Quick start", 1)[1].split("```", 2)[1]
    return [ln.strip() for ln in block.splitlines() if ln.strip() and not ln.lstrip().startswith(("#", "bash", "sh"))]


def test_quickstart_has_two_commands_demo_and_tests():
    cmds = _quickstart_commands()
    assert len(cmds) == 2, cmds
    assert "texprep demo" in cmds[0]
    assert "pytest" in cmds[1]


def test_ci_runs_the_readme_test_command_verbatim():
    ci = (REPO / ".ci" / "run").read_text()
    assert _quickstart_commands()[1] in ci
