"""Errors name the real problem (issue 22, B18): a parent that is a file, a symlink loop, a
dangling symlink, a FIFO where a model should be — never "not a run record", "File exists",
"is a folder" or "it already exists" for them."""

from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from texprep.atomic import os_error, write_bytes
from texprep.batch.records import read_previous
from texprep.errors import InputError, kind_of
from texprep.geometry.io import load_mesh
from texprep.recipe import load_recipe


@pytest.fixture
def odd(tmp_path, monkeypatch):
    """A file, a symlink loop, a dangling symlink and a FIFO, in the current folder."""
    monkeypatch.chdir(tmp_path)
    Path("afile").write_text("mine")
    os.symlink("loop2", "loop1")
    os.symlink("loop1", "loop2")
    os.symlink("nowhere", "dangling")
    os.mkfifo("fifo.obj")
    return tmp_path


def test_kind_of_says_what_is_there(odd):
    assert kind_of("afile") == "a file" and kind_of(".") == "a folder"
    assert kind_of("fifo.obj") == "a FIFO (named pipe)"
    assert kind_of("loop1") == "a symlink loop" and kind_of("dangling") == "a symlink to nothing"
    assert kind_of("afile/x") == "under a file, not a folder"


def test_a_write_under_a_file_names_that_file(odd):
    with pytest.raises(InputError) as info:
        write_bytes("afile/sub/x.json", b"{}")  # mkdir says "File exists"
    assert str(info.value) == "afile/sub/x.json: cannot write: afile is a file, not a folder"
    assert Path("afile").read_text() == "mine"
    err = os_error(OSError(errno.ENOTDIR, "Not a directory"), "afile/x.png")
    assert err.message == "cannot write: afile is a file, not a folder"


def test_a_dangling_symlink_is_named_as_one(odd):
    err = os_error(FileExistsError(errno.EEXIST, "File exists"), "dangling", "cannot use the output folder")
    assert "symlink to nothing" in err.message and "exists" not in err.message
    assert os.readlink("dangling") == "nowhere"


@pytest.mark.parametrize(("out", "says"), [("afile/sub", "afile is a file, not a folder"),
                                           ("loop1", "symlink loop")])
def test_a_run_record_behind_a_file_or_a_loop_is_not_called_foreign(odd, out, says):
    with pytest.raises(InputError) as info:
        read_previous(Path(out) / "run.json")
    assert says in str(info.value) and "not a texprep run record" not in str(info.value)


@pytest.mark.parametrize(("model", "says"), [("fifo.obj", "not a file: it is a FIFO (named pipe)"),
                                             ("loop1", "it is a symlink loop"), ("dangling", "it is a symlink to nothing")])
def test_a_model_that_is_not_a_file_says_what_it_is(odd, model, says):
    with pytest.raises(InputError, match=re.escape(says)):
        load_mesh(model)  # returns at once: a FIFO is never opened


def test_a_recipe_model_that_is_a_fifo_is_not_called_a_folder(odd):
    Path("r.toml").write_text('name = "r"\noutput = "out"\ntemplate = "{model}.glb"\n[inputs]\nmodel = "fifo.obj"\n'
                              '[[stage]]\nuse = "load"\n[[stage]]\nuse = "export.glb"\n')
    with pytest.raises(InputError) as info:
        load_recipe(Path("r.toml"))
    assert "FIFO" in str(info.value) and "is a folder" not in str(info.value)


@pytest.mark.slow
@pytest.mark.parametrize(("out", "says"), [("afile/sub", "afile is a file, not a folder"),
                                           ("dangling", "symlink to nothing")])
def test_run_names_the_real_problem_with_its_output(odd, data_dir, out, says):
    Path("r.toml").write_text(f'name = "r"\noutput = "o"\ntemplate = "{{model}}.glb"\n[inputs]\n'
                              f'model = "{data_dir}/models/suzanne.obj"\n[[stage]]\nuse = "load"\n'
                              '[[stage]]\nuse = "export.glb"\n')
    res = subprocess.run([sys.executable, "-m", "texprep", "run", "r.toml", "-o", out], capture_output=True, text=True)
    assert res.returncode == 2 and says in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert os.readlink("dangling") == "nowhere" and Path("afile").read_text() == "mine"
