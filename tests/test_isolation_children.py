"""The pymeshlab fallback reader and the atlas packer run in an isolated child, and it is contained.

As the xatlas tests do, each test reaches the child through texprep.isolate's own Popen and
stops it (SIGSTOP: it hangs) or kills it (SIGSEGV: it crashes) as it starts. Work done in this
process instead could be neither stopped nor killed that way: the load or the pack would
succeed, and these tests fail.
"""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest
import trimesh

from texprep import registry
from texprep.context import RunContext
from texprep.errors import InputError, NativeCrash
from texprep.geometry.atlas import PACK_MODULE, atlas_layout
from texprep.geometry.io import load_mesh
from texprep.types import Asset, Mesh

# ASCII tristrips: trimesh reads no faces from them, so the pymeshlab fallback reads this file
STRIP_PLY = """ply
format ascii 1.0
element vertex 4
property float x
property float y
property float z
element tristrips 1
property list int int vertex_indices
end_header
0 0 0
1 0 0
0 1 0
1 1 0
4 0 1 2 3
"""


@pytest.fixture
def strip(tmp_path) -> Path:
    path = tmp_path / "strip.ply"
    path.write_text(STRIP_PLY)
    return path


@pytest.fixture
def children(isolated_children):
    """Every isolated child started (its module), and what to do to each as it starts."""
    return isolated_children


def _box() -> Mesh:
    tm = trimesh.creation.box()
    return Mesh(np.asarray(tm.vertices), np.asarray(tm.faces), name="box.obj")


@pytest.mark.slow
def test_the_pymeshlab_fallback_reads_in_a_child(strip, children):
    started, _ = children
    mesh = load_mesh(strip)
    assert mesh.n_faces == 2  # the two triangles of the strip: pymeshlab read it
    assert started == ["texprep.geometry.io"]


@pytest.mark.slow
def test_a_hanging_pymeshlab_child_times_out_as_one_line_naming_the_file(strip, children, monkeypatch):
    monkeypatch.setenv("TEXPREP_CHILD_TIMEOUT", "0.5")
    children[1]["signal"] = signal.SIGSTOP
    with pytest.raises(InputError) as info:
        load_mesh(strip)
    assert str(info.value) == f"{strip}: cannot parse mesh: pymeshlab reading 'strip.ply': timed out after 0.5 s"
    assert info.value.exit_code == 2


@pytest.mark.slow
def test_a_crashing_pymeshlab_child_is_one_line_and_this_process_lives(strip, children):
    children[1]["signal"] = signal.SIGSEGV
    with pytest.raises(InputError) as info:
        load_mesh(strip)
    assert str(info.value) == f"{strip}: cannot parse mesh: pymeshlab reading 'strip.ply': native crash (signal SIGSEGV)"


@pytest.mark.slow
def test_the_atlas_packer_packs_in_a_child_by_default(children):
    started, _ = children
    layout = atlas_layout(_box(), uv_space="atlas")
    assert layout.stats["atlas_width"] > 0
    assert started == [PACK_MODULE]
    started.clear()
    atlas_layout(_box(), uv_space="tiles")  # no packing: no child
    assert started == []


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "words"), [(signal.SIGSTOP, "timed out after 2 s"),
                                            (signal.SIGSEGV, "native crash (signal SIGSEGV)")], ids=["hang", "crash"])
def test_a_hanging_or_crashing_packer_is_contained(children, sig, words):
    children[1]["signal"] = sig
    with pytest.raises(NativeCrash) as info:
        atlas_layout(_box(), uv_space="atlas", timeout=2.0)
    assert str(info.value) == f"atlas on 'box.obj': {words}"


@pytest.mark.slow
def test_the_uv_atlas_stage_packs_isolated_with_the_runs_timeout(children):
    children[1]["signal"] = signal.SIGSTOP
    asset = Asset(mesh=_box())
    stage = registry.make("uv.atlas", uv_space="atlas")
    with pytest.raises(NativeCrash, match=r"timed out after 2 s$"):
        registry.run([stage], asset, RunContext(timeout=2.0))
    assert children[0] == [PACK_MODULE]
