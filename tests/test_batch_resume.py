"""A batch killed halfway (SIGKILL) resumes to the same bytes; ^C stops it cleanly (one line)."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from batch_stages import output_bytes, resume_plan

from texprep.batch import run_batch
from texprep.samples.packs import write_sample_pack

TESTS = Path(__file__).resolve().parent
PAUSE = 0.4  # seconds per cell on top of its real work, so a kill lands halfway


def _start(out: Path, data: Path, pack: Path, workers: int = 2, gate: Path | None = None) -> subprocess.Popen:
    gate_arg = None if gate is None else str(gate)
    code = (f"import batch_stages; batch_stages.drive({str(out)!r}, {str(data)!r}, {str(pack)!r}, {PAUSE}, "
            f"{workers}, {gate_arg!r})")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def _wait_for_said(proc: subprocess.Popen, status: str, limit: float = 240) -> str:
    """The id of the first cell the batch says finished with ``status`` (its record is in hand)."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.1)
        if not ready:
            assert proc.poll() is None, proc.stderr.read()
            continue
        line = proc.stdout.readline()
        assert line, f"the batch ended early: {proc.stderr.read()}"
        said, _, cell = line.strip().partition(" ")
        if said == status:
            return cell
    raise AssertionError(f"no cell said {status} within {limit} s")


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (pool workers are children of a forkserver, so grandchildren)."""
    parent_of = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent_of[int(entry.name)] = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parent_of.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pids: set[int]) -> set[int]:
    out = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.add(pid)
    return out


def _gone(pids: set[int], limit: float = 10) -> bool:
    """Every process of ``pids`` exits within ``limit`` seconds."""
    deadline = time.monotonic() + limit
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not _alive(pids)


def _wait_for_ok(run_json: Path, proc: subprocess.Popen, at_least: int, total: int, limit: float = 240) -> list[str]:
    """Poll run.json until ``at_least`` cells are ok (and some are not); their ids."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        try:
            cells = json.loads(run_json.read_text())["cells"]  # always whole: written by rename
        except FileNotFoundError:
            cells = []
        done = [c["id"] for c in cells if c["status"] == "ok"]
        if at_least <= len(done) < total:
            return done
        time.sleep(0.01)
    raise AssertionError("the batch never got halfway")


@pytest.fixture(scope="module")
def clean(data_dir, tmp_path_factory):
    """An uninterrupted run (plain loop) of the plan the killed runs use."""
    root = tmp_path_factory.mktemp("resume")
    pack = write_sample_pack(root / "tiles", size=32, name="tiles")
    plan = resume_plan(root / "clean", data_dir, pack, 0.0)
    summary = run_batch(plan, workers=1)
    assert summary["summary"]["ok"] == len(plan.cells)
    return pack, plan, output_bytes(plan)


def test_sigkill_halfway_then_rerun_runs_only_unfinished_cells_and_gives_the_same_bytes(data_dir, clean, tmp_path):
    pack, clean_plan, expected = clean
    out = tmp_path / "out"
    plan = resume_plan(out, data_dir, pack, PAUSE)
    total = len(plan.cells)
    proc = _start(out, data_dir, pack)
    done = _wait_for_ok(out / "run.json", proc, 2, total)
    workers = _descendants(proc.pid)
    assert workers, "the pool had no worker processes"
    os.kill(proc.pid, signal.SIGKILL)  # the parent only: its workers must follow by themselves
    proc.wait(10)
    assert _gone(workers), "pool workers outlived their parent"

    recorded = json.loads((out / "run.json").read_text())
    assert recorded["run"]["state"] == "running"
    ok_before = [c["id"] for c in recorded["cells"] if c["status"] == "ok"]
    assert set(done) <= set(ok_before) and len(ok_before) < total
    for name, data in expected.items():  # whatever is at an output path is whole, never half
        path = out / name
        if path.exists():
            assert path.read_bytes() == data, name

    summary = run_batch(plan, workers=2)
    by_status = {s: [c["id"] for c in summary["cells"] if c["status"] == s] for s in ("ok", "skipped", "failed")}
    assert by_status["skipped"] == ok_before
    assert sorted(by_status["ok"]) == sorted(c.id for c in plan.cells if c.id not in ok_before)
    assert not by_status["failed"]
    assert output_bytes(plan) == expected
    leftovers = sorted(p.name for p in out.iterdir() if p.name != "run.json" and not p.name.endswith(".glb"))
    assert leftovers == [], leftovers  # no staging files or folders left behind


@pytest.mark.parametrize("workers", [2, 1])
def test_sigint_stops_workers_and_leaves_a_consistent_run_json(data_dir, clean, tmp_path, workers):
    pack, _, expected = clean
    out = tmp_path / "out"
    gate = tmp_path / "gate"  # never opened: only the first cell can finish before the signal
    gate.mkdir()
    proc = _start(out, data_dir, pack, workers, gate)
    first = _wait_for_said(proc, "ok")  # the runner holds its record (run.json may lag: throttled)
    workers = _descendants(proc.pid)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # what ^C in a terminal does: the whole process group
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 130, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted" in lines[0] and "run again to resume" in lines[0], err
    assert _gone(workers)
    doc = json.loads((out / "run.json").read_text())
    assert doc["run"]["state"] == "interrupted"
    counts = doc["summary"]
    assert counts["ok"] == 1 and counts["pending"] == 11 and counts["failed"] == 0
    assert [c["id"] for c in doc["cells"] if c["status"] == "ok"] == [first]
    for cell in doc["cells"]:
        if cell["status"] == "ok":
            (o,) = cell["outputs"]
            assert (out / o["path"]).read_bytes() == expected[o["path"]]


def test_file_hashes_are_kept_between_runs_but_not_for_files_changed_just_before(tmp_path):
    from texprep.batch import hashing

    old, new, cache = tmp_path / "old.bin", tmp_path / "new.bin", tmp_path / "cache" / "hashes.json"
    old.write_bytes(b"a" * 100)
    new.write_bytes(b"b" * 100)
    past = time.time() - 60
    os.utime(old, (past, past))
    h_old, h_new = hashing.file_sha256(old), hashing.file_sha256(new)
    hashing.save_cache(cache)
    hashing.clear_cache()
    # same size and modification time, other bytes: a cached hash is trusted, a racy one is not
    st_old, st_new = old.stat(), new.stat()
    old.write_bytes(b"c" * 100)
    new.write_bytes(b"d" * 100)
    os.utime(old, ns=(st_old.st_atime_ns, st_old.st_mtime_ns))
    os.utime(new, ns=(st_new.st_atime_ns, st_new.st_mtime_ns))
    hashing.load_cache(cache)
    try:
        assert hashing.file_sha256(old) == h_old  # read from hashes.json: the file was not read
        assert hashing.file_sha256(new) != h_new  # written within 2 s of the save: hashed again
    finally:
        hashing.clear_cache()
