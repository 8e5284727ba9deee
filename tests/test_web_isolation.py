"""export.web and `texprep optimize` run the web output's native part (meshoptimizer's encoders
and simplifier, Pillow's codecs) in an isolated child, and it is contained.

As the xatlas and packer tests do (tests/test_isolation_children.py), each test reaches the child
through texprep.isolate's own Popen and stops it (SIGSTOP: it hangs) or kills it (SIGSEGV: it
crashes) as it starts. Were the work done in this process, the run would succeed and these fail.
"""

from __future__ import annotations

import signal

import pytest
from python_deps import require_package
from typer.testing import CliRunner
from web_assets import textured_stages, write_plain

from texprep import registry
from texprep.cli.app import app
from texprep.context import RunContext
from texprep.errors import NativeCrash
from texprep.web.run import WORKER_MODULE, optimize_file

require_package("meshoptimizer")


@pytest.fixture
def children(isolated_children):
    """The module of every isolated child started, and a signal sent to each web child as it starts."""
    isolated_children[1]["module"] = WORKER_MODULE  # the web child only
    return isolated_children


def _run(tmp_path, **ctx):
    stages = [*textured_stages(tmp_path, size=64), registry.make("export.web", name="w.glb", lod=(0.5,))]
    return registry.run(stages, None, RunContext(out_dir=tmp_path, cache_dir=tmp_path / "cache", label="torus", **ctx))


@pytest.mark.slow
def test_export_web_optimizes_in_one_child_unless_the_run_says_not(tmp_path, children):
    started, _ = children
    asset = _run(tmp_path)
    assert started.count(WORKER_MODULE) == 1
    assert asset.outputs.web["bytes"] == (tmp_path / "w.glb").stat().st_size
    assert "EXT_meshopt_compression" in asset.outputs.web["extensions"]
    started.clear()
    in_process = _run(tmp_path / "b", isolate=False)
    assert WORKER_MODULE not in started
    assert (tmp_path / "b" / "w.glb").read_bytes() == (tmp_path / "w.glb").read_bytes()  # same work, same bytes
    assert in_process.outputs.web["geometry"] == asset.outputs.web["geometry"]


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "words"), [(signal.SIGSTOP, "timed out after 3 s"),
                                            (signal.SIGSEGV, "native crash (signal SIGSEGV)")], ids=["hang", "crash"])
def test_a_hanging_or_crashing_web_child_is_one_error_and_nothing_is_written(tmp_path, children, sig, words):
    children[1]["signal"] = sig
    with pytest.raises(NativeCrash) as info:
        _run(tmp_path, timeout=3.0)
    assert str(info.value) == f"web output of 'torus': {words}"
    assert info.value.exit_code == 3
    assert not (tmp_path / "w.glb").exists()


@pytest.mark.slow
def test_optimize_file_is_isolated_with_its_timeout(tmp_path, children):
    src = write_plain(tmp_path)
    children[1]["signal"] = signal.SIGSTOP
    with pytest.raises(NativeCrash, match=r"^web output of 'plain.glb': timed out after 2 s$"):
        optimize_file(src, tmp_path / "o.glb", timeout=2.0)
    assert not (tmp_path / "o.glb").exists()


@pytest.mark.slow
def test_a_crash_in_unwrap_web_is_one_line_and_exit_3(tmp_path, children, monkeypatch):
    import trimesh

    trimesh.creation.torus(1.0, 0.3, major_sections=24, minor_sections=12).export(tmp_path / "t.obj")
    children[1]["signal"] = signal.SIGSEGV
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["unwrap", "t.obj", "--method", "box", "--web", "-o", "t.web.glb"])
    assert res.exit_code == 3, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert lines == ["error: web output of 't.obj': native crash (signal SIGSEGV)"]
    assert not (tmp_path / "t.web.glb").exists()
