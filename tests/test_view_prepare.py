"""texprep view's preparation: stage list -> cached folder of render-ready buffers; the job table."""

from __future__ import annotations

import json
import subprocess
import sys
import threading

import numpy as np
import pytest

from texprep.view import catalog, prepare
from texprep.view.jobs import Jobs


def test_an_asset_is_prepared_once_into_its_content_hash_folder(tmp_path):
    cat = catalog.build()
    model, pack = cat.models["bust"], cat.packs["tiles"]
    said: list[str] = []
    folder = prepare.prepare_asset(model, pack, "spherical", tmp_path, said.append)
    assert folder.name == prepare.asset_key(model, pack, "spherical")
    assert said[0] == "stage 1/7: load" and said[-1] == "stage 7/7: buffers"
    scene = json.loads((folder / "scene.json").read_text())
    assert (folder / "mesh.bin").stat().st_size == scene["vertices"] * 48 + scene["indices"] * 4
    assert scene["faces"] * 3 == scene["indices"] and scene["method"] == "spherical"
    assert {"ALBEDO_MAP", "ARM_MAP", "NORMAL_MAP"} <= set(scene["parts"][0]["defines"])
    assert scene["metrics"]["l2_stretch"] >= 1.0 and scene["cull"] is True
    for metric in ("stretch", "angle", "area"):
        assert (folder / f"faces_{metric}.bin").stat().st_size == scene["faces"] * 12
    stamp = (folder / "scene.json").stat().st_mtime_ns
    assert prepare.prepare_asset(model, pack, "spherical", tmp_path) == folder  # cached: not redone
    assert (folder / "scene.json").stat().st_mtime_ns == stamp
    assert prepare.asset_key(model, pack, "box") != folder.name
    assert not [p for p in (tmp_path / "assets").iterdir() if p.name != folder.name]  # no staging left


def test_motion_faces_are_fewer_valid_and_keep_the_winding():
    from texprep.render.scene import prepare as unit_sphere
    from texprep.samples.models import torus

    p = unit_sphere(torus(sections=256, rings=128))
    pos, faces = p.vertices[:, :3].astype(np.float64), p.indices.reshape(-1, 3)
    coarse = prepare.motion_faces(pos, faces, target=8000).reshape(-1, 3)
    assert 1000 < len(coarse) <= 8000 and coarse.max() < len(pos)
    assert (coarse[:, 0] != coarse[:, 1]).all() and (coarse[:, 1] != coarse[:, 2]).all()

    def volume(f):
        a, b, c = pos[f[:, 0]], pos[f[:, 1]], pos[f[:, 2]]
        return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6

    assert volume(coarse) > 0.8 * volume(faces) > 0  # outward, about the same solid


def test_a_second_request_joins_the_running_job():
    jobs, gate, runs = Jobs(), threading.Event(), []

    def work(say):
        runs.append(1)
        say("half way")
        gate.wait(10)
        return 42

    first = jobs.start("k", work)
    second = jobs.start("k", work)
    assert second is first
    assert jobs.wait(first, 0.2)["state"] == "running"
    gate.set()
    assert jobs.wait(second, 10) == {"state": "ready", "result": 42} and runs == [1]


@pytest.mark.slow
def test_the_figures_are_texprep_reports(data_dir, tmp_path):
    model, pack = data_dir / "models" / "suzanne.obj", data_dir / "textures" / "metal_plate"
    subprocess.run([sys.executable, "-m", "texprep", "report", str(model), "--methods", "spherical,box", "--pack", str(pack),
                    "-o", str(tmp_path / "report"), "--no-figures", "--no-renders"], check=True, capture_output=True, timeout=300)
    cells = {c["method"]: c["metrics"] for c in json.loads((tmp_path / "report" / "report.json").read_text())["models"][0]["cells"]}
    cat = catalog.build([model], [pack])
    for method, want in cells.items():
        folder = prepare.prepare_asset(cat.models["suzanne"], cat.packs["metal_plate"], method, tmp_path / "cache")
        got = json.loads((folder / "scene.json").read_text())["metrics"]
        for key in ("l2_stretch", "linf_stretch", "flipped_faces", "charts"):
            assert got[key] == pytest.approx(want[key], rel=1e-9), (method, key)
        assert got["angle"]["mean"] == pytest.approx(want["angle"]["mean"], rel=1e-9)


def test_a_job_failed_by_its_input_is_kept_another_failure_runs_again():
    from texprep.errors import InputError

    jobs, calls = Jobs(), []

    def bad_input(say):
        calls.append("input")
        raise InputError("broken.obj: line 3: bad face")

    def full_disk(say):
        calls.append("disk")
        raise OSError(28, "No space left on device")

    first = jobs.start("a", bad_input)
    assert jobs.wait(first, 10) == {"state": "error", "error": "broken.obj: line 3: bad face"}
    assert jobs.start("a", bad_input) is first
    disk = jobs.start("b", full_disk)
    assert jobs.wait(disk, 10)["state"] == "error"
    again = jobs.start("b", full_disk)
    assert again is not disk and jobs.wait(again, 10)["state"] == "error"
    assert calls == ["input", "disk", "disk"]
