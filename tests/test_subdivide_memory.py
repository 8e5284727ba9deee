"""A bake's peak memory is estimated from its face count and refused, before subdividing, when
it cannot fit (issue 22, B13: 21 M faces died as internal MemoryError after a minute)."""

from __future__ import annotations

import resource
import subprocess
import sys

import pytest

from texprep import memory
from texprep.errors import InputError
from texprep.geometry.subdivide import BAKE_BYTES_PER_FACE, check_memory


def test_what_the_process_may_take_is_a_positive_figure_with_its_reason():
    room = memory.available()
    assert room is not None  # Linux: /proc/meminfo at least
    assert 0 < room[0] < 1 << 50 and isinstance(room[1], str)


def test_a_face_count_no_machine_holds_is_refused_saying_how_much_it_needs():
    faces = 4**20  # 1.1e12 faces: about 600 TiB
    with pytest.raises(InputError) as info:
        check_memory(faces, 20)
    msg = str(info.value)
    assert f"{faces:,} faces" in msg and "needs about" in msg and "this machine has" in msg and "GiB" in msg
    check_memory(1000, 1)  # a small bake fits anywhere


def _limited(gib: int):
    def apply():
        resource.setrlimit(resource.RLIMIT_AS, (gib << 30, gib << 30))
    return apply


@pytest.mark.slow
@pytest.mark.parametrize("max_faces", ["40000000", "99999999999999999999"])
def test_bake_under_an_address_space_limit_refuses_before_subdividing(data_dir, tmp_path, max_faces):
    out = tmp_path / "b.glb"
    res = subprocess.run([sys.executable, "-m", "texprep", "bake", str(data_dir / "models" / "sphere.ply"), "--pack",
                          str(data_dir / "textures" / "metal_plate"), "--method", "spherical", "--subdivide", "7",
                          "--max-faces", max_faces, "-o", str(out)],
                         capture_output=True, text=True, preexec_fn=_limited(3), timeout=120)
    assert res.returncode == 2, res.stderr
    line = res.stderr.strip()
    assert "\n" not in line and "20,971,520 faces" in line and "ulimit -v" in line and "MemoryError" not in line
    need = float(line.split("needs about ")[1].split(" GiB")[0])
    assert need == pytest.approx(20_971_520 * BAKE_BYTES_PER_FACE / (1 << 30), rel=0.05)
    assert not out.exists()
