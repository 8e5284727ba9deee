"""Batch runs: loop and pool agree byte for byte, failing cells are recorded, bad plans refused."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from batch_stages import FailOptions, Poison, grid_plan, make_cell, output_bytes, stable

from texprep import registry
from texprep.batch import EXIT_CELLS_FAILED, RecipePlan, run_batch, run_cell
from texprep.batch.hashing import content_hash, file_sha256
from texprep.errors import InputError
from texprep.samples.packs import write_sample_pack

MODELS = ("sphere.ply", "suzanne.obj")


@pytest.fixture(scope="module")
def pack(tmp_path_factory) -> Path:
    return write_sample_pack(tmp_path_factory.mktemp("packs") / "tiles", size=32, name="tiles")


def _models(data_dir: Path) -> list[Path]:
    return [data_dir / "models" / m for m in MODELS]


def test_pool_and_loop_write_the_same_bytes_and_run_json(data_dir, pack, tmp_path):
    loop = grid_plan(tmp_path / "loop", _models(data_dir), ("box", "cylindrical"), (pack,))
    pool = grid_plan(tmp_path / "pool", _models(data_dir), ("box", "cylindrical"), (pack,))
    seen = []
    a = run_batch(loop, workers=1)
    b = run_batch(pool, workers=2, progress=lambda done, total, rec: seen.append((done, total, rec["id"])))
    assert a["summary"] == b["summary"] == {"cells": 4, "ok": 4, "failed": 0, "skipped": 0, "pending": 0}
    assert output_bytes(loop) == output_bytes(pool)
    assert stable(a) == stable(b)  # cell order is plan order, whatever order workers finished in
    assert [d for d, _, _ in seen] == [1, 2, 3, 4] and {t for _, t, _ in seen} == {4}
    assert sorted(i for _, _, i in seen) == sorted(c.id for c in pool.cells)
    on_disk = json.loads((tmp_path / "pool" / "run.json").read_text())
    assert stable(on_disk) == stable(b) and on_disk["run"]["workers"] == 2
    for cell, rec in zip(pool.cells, on_disk["cells"], strict=True):
        assert rec["id"] == cell.id and rec["status"] == "ok" and rec["error"] is None
        assert [s["name"] for s in rec["stages"]] == [s.name for s in cell.stages]
        assert rec["stages"][0]["options"]["path"] == str(cell.inputs["model"])
        assert rec["inputs"]["model"]["sha256"] == file_sha256(cell.inputs["model"])
        assert rec["inputs"]["pack"]["kind"] == "folder" and rec["inputs"]["pack"]["files"] == 6
        (out,) = rec["outputs"]
        glb = tmp_path / "pool" / out["path"]
        assert out["bytes"] == glb.stat().st_size and out["sha256"] == file_sha256(glb)
        assert glb.read_bytes()[:4] == b"glTF"
        assert [s["name"] for s in rec["timings"]["stages"]] == [s.name for s in cell.stages]


def test_failing_cells_are_recorded_with_one_line_and_the_rest_complete(data_dir, pack, tmp_path):
    ok = grid_plan(tmp_path / "out", _models(data_dir)[:1], ("box",), (pack,))
    ctx = ok.ctx
    model = _models(data_dir)[0]
    missing = make_cell(ctx, tmp_path / "nope.obj", "box", pack)
    bug = make_cell(ctx, _models(data_dir)[1], "box", None, extra=(registry.make("test.fail", kind="value"),))
    bad = make_cell(ctx, model, "spherical", None, extra=(registry.make("test.fail", kind="input"),))
    plan = replace(ok, cells=(missing, *ok.cells, bug, bad))
    for workers in (1, 2):
        summary = run_batch(plan, workers=workers, resume=False)
        assert summary["summary"] == {"cells": 4, "ok": 1, "failed": 3, "skipped": 0, "pending": 0}
        assert summary["exit_code"] == EXIT_CELLS_FAILED
        by_id = {c["id"]: c for c in summary["cells"]}
        err = by_id[missing.id]["error"]
        assert "nope.obj" in err and "\n" not in err
        assert by_id[bug.id]["error"] == "internal: ValueError: boom in suzanne second line"
        assert "Traceback" in by_id[bug.id]["traceback"]
        assert by_id[bad.id]["error"] == f"{model.stem}: this test input is bad"
        assert by_id[ok.cells[0].id]["status"] == "ok"
        assert Path(ok.cells[0].outputs[0]).is_file()
        assert not any(Path(p).exists() for c in (missing, bug, bad) for p in c.outputs)


def test_a_worker_that_segfaults_fails_only_its_own_cell(data_dir, tmp_path):
    plan = grid_plan(tmp_path / "out", _models(data_dir), ("box", "spherical"))
    crash = make_cell(plan.ctx, _models(data_dir)[0], "cylindrical", None, extra=(registry.make("test.fail", kind="segfault"),))
    plan = replace(plan, cells=(*plan.cells[:2], crash, *plan.cells[2:]))
    summary = run_batch(plan, workers=2)
    assert summary["summary"]["ok"] == 4 and summary["summary"]["failed"] == 1
    (failed,) = [c for c in summary["cells"] if c["status"] == "failed"]
    assert failed["id"] == crash.id
    assert "SIGSEGV" in failed["error"] and "\n" not in failed["error"]
    assert [c["id"] for c in summary["cells"]] == [c.id for c in plan.cells]


def test_a_cell_that_kills_workers_before_it_starts_fails_alone(data_dir, tmp_path):
    plan = grid_plan(tmp_path / "out", _models(data_dir), ("box", "spherical"))
    poison = registry.Stage("test.fail", FailOptions(payload=Poison()))
    bad = make_cell(plan.ctx, _models(data_dir)[1], "cylindrical", None, extra=(poison,))
    plan = replace(plan, cells=(plan.cells[0], bad, *plan.cells[1:]))
    summary = run_batch(plan, workers=2)
    assert [c["status"] for c in summary["cells"]] == ["ok", "failed", "ok", "ok", "ok"]
    assert "cannot unpickle this here" in summary["cells"][1]["error"]


def test_a_declared_output_the_stages_did_not_write_fails_the_cell(data_dir, tmp_path):
    plan = grid_plan(tmp_path / "out", _models(data_dir)[:1], ("box",))
    cell = plan.cells[0]
    extra = tmp_path / "out" / "also.txt"
    cell = replace(cell, outputs=(*cell.outputs, extra))
    rec = run_cell(cell, plan.ctx)
    assert rec["status"] == "failed" and "also.txt" in rec["error"] and "did not write" in rec["error"]


def _plan_of(cells, out: Path, ctx) -> RecipePlan:
    return RecipePlan("bad", None, out, tuple(cells), ctx)


def test_bad_plans_are_refused_before_anything_is_written(data_dir, tmp_path):
    base = grid_plan(tmp_path / "out", _models(data_dir), ("box",))
    a, b = base.cells
    cases = {
        "two cells have the id": [a, replace(b, id=a.id)],
        "would both write this file": [a, replace(b, outputs=a.outputs)],
        "not filesystem-safe": [replace(a, id="../up")],
        "the run record": [replace(a, outputs=(tmp_path / "out" / "run.json",))],
    }
    for needle, cells in cases.items():
        with pytest.raises(InputError, match=needle):
            run_batch(_plan_of(cells, base.out_dir, base.ctx))
    for kw, needle in (({"executor": "ray"}, "executor must be"), ({"workers": 0}, "workers must be")):
        with pytest.raises(InputError, match=needle):
            run_batch(base, **kw)
    assert not (tmp_path / "out").exists()


def test_resume_skips_unchanged_cells_and_reruns_changed_ones(data_dir, pack, tmp_path):
    models, pack_copy = tmp_path / "models", tmp_path / "pack"
    models.mkdir()
    shutil.copytree(pack, pack_copy)
    for m in MODELS:
        shutil.copy(data_dir / "models" / m, models / m)
    mine = [models / m for m in MODELS]
    plan = grid_plan(tmp_path / "out", mine, ("box", "spherical"), (pack_copy,))

    def statuses(p=plan, **kw):
        return [c["status"] for c in run_batch(p, workers=1, **kw)["cells"]]

    first = run_batch(plan, workers=2)
    assert first["summary"]["ok"] == 4
    again = run_batch(plan, workers=2)
    assert again["summary"] == {"cells": 4, "ok": 0, "failed": 0, "skipped": 4, "pending": 0}
    assert [c["outputs"] for c in again["cells"]] == [c["outputs"] for c in first["cells"]]

    # suzanne's content changes (same name, cells 2 and 3) and cell 0's output is deleted
    with open(mine[1], "a") as fh:
        fh.write("# edited\n")
    Path(plan.cells[0].outputs[0]).unlink()
    assert statuses() == ["ok", "skipped", "ok", "ok"]
    assert Path(plan.cells[0].outputs[0]).is_file()
    # cell 1's output is corrupted in place (same size)
    out = Path(plan.cells[1].outputs[0])
    raw = bytearray(out.read_bytes())
    raw[-1] ^= 0xFF
    out.write_bytes(bytes(raw))
    # cell 1's output is edited in place (same size): not provably texprep's any more, so the
    # cell fails naming it and keeps it; with overwrite it runs again
    assert statuses() == ["skipped", "failed", "skipped", "skipped"]
    assert out.read_bytes() == bytes(raw)
    assert statuses(replace(plan, ctx=replace(plan.ctx, overwrite=True))) == ["skipped", "ok", "skipped", "skipped"]
    assert out.read_bytes() != bytes(raw)
    # a stage option changes: only that cell reruns
    cell = plan.cells[3]
    changed = replace(cell, stages=(*cell.stages[:2], registry.make("uv.spherical", tile_size=0.5), *cell.stages[3:]))
    plan = replace(plan, cells=(*plan.cells[:3], changed))
    assert statuses(plan) == ["skipped", "skipped", "skipped", "ok"]
    # the pack's content changes (a file is added): every cell runs; so does resume=False
    before = content_hash(pack_copy)["sha256"]
    (pack_copy / "notes.txt").write_text("x")
    assert content_hash(pack_copy)["sha256"] != before
    assert statuses(plan) == ["ok"] * 4
    assert statuses(plan) == ["skipped"] * 4
    assert statuses(plan, resume=False) == ["ok"] * 4


def test_a_failed_cell_runs_again_on_resume(data_dir, tmp_path):
    plan = grid_plan(tmp_path / "out", _models(data_dir)[:1], ("box",))
    model = tmp_path / "late.obj"
    late = make_cell(plan.ctx, model, "box", None)
    plan = replace(plan, cells=(*plan.cells, late))
    assert [c["status"] for c in run_batch(plan, workers=1)["cells"]] == ["ok", "failed"]
    shutil.copy(data_dir / "models" / "suzanne.obj", model)  # the missing input appears
    assert [c["status"] for c in run_batch(plan, workers=1)["cells"]] == ["skipped", "ok"]


def test_a_run_json_that_texprep_did_not_write_is_refused_and_kept(data_dir, tmp_path):
    plan = grid_plan(tmp_path / "out", _models(data_dir)[:1], ("box",))
    (tmp_path / "out").mkdir()
    mine = tmp_path / "out" / "run.json"
    mine.write_text('{"my": "notes"}')
    with pytest.raises(InputError, match="is not a texprep run record") as info:
        run_batch(plan, workers=1)
    assert str(mine) in str(info.value)
    assert mine.read_text() == '{"my": "notes"}' and not Path(plan.cells[0].outputs[0]).exists()
    forced = replace(plan, ctx=replace(plan.ctx, overwrite=True))
    assert run_batch(forced, workers=1)["summary"]["ok"] == 1
    assert json.loads(mine.read_text())["format"] == "texprep-run/1"


def test_a_script_without_a_main_guard_runs_once_with_a_pool(data_dir, tmp_path):
    script = tmp_path / "batch_script.py"
    script.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from pathlib import Path\n"
        "from batch_stages import grid_plan\n"
        "from texprep.batch import run_batch\n"
        "print('script body ran', flush=True)\n"
        f"plan = grid_plan(Path({str(tmp_path / 'out')!r}), [Path({str(_models(data_dir)[0])!r})], ('box', 'spherical'))\n"
        "s = run_batch(plan, workers=2)\n"
        "print(s['summary']['ok'], [c['error'] for c in s['cells']])\n"
    )
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split("\n")[:2] == ["script body ran", "2 [None, None]"], res.stdout


def test_a_second_run_into_the_same_folder_is_refused_while_the_first_runs(data_dir, tmp_path):
    import fcntl
    import os

    plan = grid_plan(tmp_path / "out", _models(data_dir)[:1], ("box",))
    (tmp_path / "out").mkdir()
    fd = os.open(tmp_path / "out", os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)  # what a running batch holds
    try:
        with pytest.raises(InputError, match="another texprep run is writing to this output folder"):
            run_batch(plan, workers=1)
        assert list((tmp_path / "out").iterdir()) == []
    finally:
        os.close(fd)
    assert run_batch(plan, workers=1)["summary"]["ok"] == 1
