"""The Dask executor on a real LocalCluster of worker processes equals the local pool, byte for byte."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import distributed  # the texprep[dask] extra, also in the test extra: imported, not skipped
import pytest
from batch_stages import grid_plan, output_bytes, stable

from texprep.batch import run_batch
from texprep.errors import InputError
from texprep.samples.packs import write_sample_pack

MODELS = ("sphere.ply", "suzanne.obj", "gazebo.obj")
METHODS = ("box", "cylindrical")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cl:
        yield cl


def test_local_cluster_writes_the_same_bytes_and_records_as_the_local_pool(data_dir, cluster, tmp_path):
    pack = write_sample_pack(tmp_path / "tiles", size=32, name="tiles")
    models = [data_dir / "models" / m for m in MODELS]
    local = grid_plan(tmp_path / "local", models, METHODS, (pack,))
    dask = grid_plan(tmp_path / "dask", models, METHODS, (pack,))
    seen = []
    a = run_batch(local, workers=2)
    b = run_batch(dask, executor="dask", scheduler=cluster.scheduler_address,
                  progress=lambda done, total, rec: seen.append(done))
    assert b["summary"] == {"cells": 6, "ok": 6, "failed": 0, "skipped": 0, "pending": 0}
    assert output_bytes(local) == output_bytes(dask)
    assert stable(a) == stable(b)
    assert seen == [1, 2, 3, 4, 5, 6]
    on_disk = json.loads((tmp_path / "dask" / "run.json").read_text())
    assert on_disk["run"]["executor"] == "dask" and on_disk["run"]["scheduler"] == cluster.scheduler_address
    # resume works the same through Dask: nothing left to do, nothing submitted
    again = run_batch(dask, executor="dask", scheduler=cluster)
    assert again["summary"]["skipped"] == 6


def test_a_failing_cell_on_dask_is_recorded_and_the_rest_complete(data_dir, cluster, tmp_path):
    models = [data_dir / "models" / "sphere.ply", tmp_path / "missing.obj"]
    plan = grid_plan(tmp_path / "out", models, ("box",))
    client = distributed.Client(cluster)
    try:
        summary = run_batch(plan, executor="dask", scheduler=client)
    finally:
        client.close()
    assert [c["status"] for c in summary["cells"]] == ["ok", "failed"]
    assert "missing.obj" in summary["cells"][1]["error"]


def test_a_scheduler_that_does_not_answer_fails_in_seconds_and_writes_nothing(data_dir, tmp_path):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    plan = grid_plan(tmp_path / "out", [data_dir / "models" / "sphere.ply"], ("box",))
    t0 = time.monotonic()
    with pytest.raises(InputError, match=f"tcp://127.0.0.1:{port} did not answer") as info:
        run_batch(plan, executor="dask", scheduler=f"tcp://127.0.0.1:{port}")
    assert time.monotonic() - t0 < 15
    assert info.value.exit_code == 2 and "\n" not in str(info.value)
    assert not (tmp_path / "out").exists()


def test_the_cli_with_a_dead_scheduler_says_one_line_and_exits_2(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    recipe = Path(__file__).resolve().parents[1] / "pipelines" / "demo.toml"
    res = subprocess.run(
        [sys.executable, "-m", "texprep", "run", str(recipe), "-o", str(tmp_path / "out"),
         "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{port}"],
        capture_output=True, text=True, timeout=120,
    )
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and f"127.0.0.1:{port} did not answer" in lines[0], res.stderr
    assert not (tmp_path / "out").exists()
