"""Dask cells get absolute paths, and an "ok" whose outputs are not where run.json says is a failure.

The workers of the cluster below start in a folder of their own, as remote workers do: a
relative ``-o`` shipped as it is would land in their working folder, not the caller's.
"""

from __future__ import annotations

import os
from pathlib import Path

import distributed
import pytest
from batch_stages import grid_plan

from texprep.batch import run_batch
from texprep.batch.dask_executor import outputs_seen
from texprep.batch.executor import run_loop


@pytest.fixture
def elsewhere_cluster(tmp_path, monkeypatch):
    """A LocalCluster whose worker processes run in tmp/workers, while the caller is in tmp/here."""
    (tmp_path / "workers").mkdir()
    (tmp_path / "here").mkdir()
    monkeypatch.chdir(tmp_path / "workers")
    with distributed.LocalCluster(n_workers=1, processes=True, threads_per_worker=1, dashboard_address=None) as cl:
        monkeypatch.chdir(tmp_path / "here")
        yield cl


@pytest.mark.slow
def test_a_relative_output_folder_lands_where_the_caller_is_and_resumes(data_dir, tmp_path, elsewhere_cluster):
    plan = grid_plan(Path("out"), [data_dir / "models" / "sphere.ply"], ("box", "cylindrical"))
    summary = run_batch(plan, executor="dask", scheduler=elsewhere_cluster.scheduler_address)
    assert summary["summary"]["ok"] == 2, summary["cells"]
    for cell in summary["cells"]:
        for out in cell["outputs"]:
            assert not Path(out["path"]).is_absolute()  # run.json stays portable
            assert (tmp_path / "here" / "out" / out["path"]).stat().st_size == out["bytes"]
    assert not (tmp_path / "workers" / "out").exists()
    again = run_batch(plan, executor="dask", scheduler=elsewhere_cluster.scheduler_address)
    assert again["summary"]["skipped"] == 2


def test_an_ok_record_whose_outputs_are_not_here_becomes_a_failure(data_dir, tmp_path):
    plan = grid_plan(tmp_path / "out", [data_dir / "models" / "sphere.ply"], ("box",))
    records = []
    run_loop(list(enumerate(plan.cells)), plan.ctx, lambda i, r: records.append(r))
    (record,) = records
    assert record["status"] == "ok"
    assert outputs_seen(record, plan.cells[0], plan.ctx) is record  # all there: unchanged
    glb = tmp_path / "out" / record["outputs"][0]["path"]
    os.truncate(glb, 10)  # another file at that path, as a worker on another disk leaves it
    failed = outputs_seen(record, plan.cells[0], plan.ctx)
    assert failed["status"] == "failed" and str(glb) in failed["error"] and "not here" in failed["error"]
    glb.unlink()
    assert outputs_seen(record, plan.cells[0], plan.ctx)["status"] == "failed"
