"""Issue #7, the environment: a full or read-only disk, killed runs and their leftovers.

A full disk is a real tiny tmpfs (needs root and mount; skipped otherwise), a killed run is a real
SIGKILL of a child process at a chosen point of the swap (docs/safety.md).
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from test_safety_folders import listing
from test_safety_outputs import one_error_line, run

from texprep.atomic import MARKER, atomic_dir, recover
from texprep.errors import InputError
from texprep.ingest import ingest_pack
from texprep.samples.packs import write_sample_pack


def _mount(path: Path, *options: str) -> None:
    path.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", ",".join(options), "tmpfs", str(path)],
                         capture_output=True, text=True, timeout=30)
    if res.returncode != 0:
        msg = f"cannot mount a tmpfs here (needs root): {res.stderr.strip()}"
        if os.environ.get("CI"):  # CI runs as root: the real full-disk tests must run there
            pytest.fail(msg)
        pytest.skip(msg)


@pytest.fixture
def tiny(tmp_path):
    """A 1 MiB file system: its own 'disk' that texprep's outputs can fill."""
    path = tmp_path / "tiny"
    _mount(path, "size=1m")
    yield path
    subprocess.run(["umount", "-l", str(path)], timeout=30)


def fill(folder: Path, leave: int) -> None:
    """Fill ``folder``'s file system until only about ``leave`` bytes are free."""
    st = os.statvfs(folder)
    free = st.f_bavail * st.f_frsize
    with open(folder / "ballast", "wb") as fh:
        fh.write(b"\0" * max(0, free - leave))


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".texprep-"))


def test_full_disk_mid_report_keeps_the_old_report_whole(data_dir, tiny):
    out = tiny / "rep"
    model = data_dir / "models" / "suzanne.obj"
    res = run("report", model, "-o", out, "--methods", "box", "--no-figures")
    assert res.returncode == 0, res.stderr
    before = listing(out)
    fill(tiny, 8 * 1024)  # too little for a second copy of the report
    line = one_error_line(run("report", model, "-o", out, "--methods", "box,spherical", "--no-figures"))
    assert str(out) in line and "no space" in line and ".texprep-" not in line
    assert listing(out) == before  # every old file, none of the new ones
    assert leftovers(tiny) == []


def test_full_disk_mid_ingest_keeps_the_old_output(tiny, tmp_path):
    raw = write_sample_pack(tmp_path / "raw", size=128)
    out = tiny / "ing"
    ingest_pack(raw, out)
    before = listing(out)
    fill(tiny, 16 * 1024)
    line = one_error_line(run("ingest", raw, "-o", out, "--tile-size-m", "2"))
    assert str(out) in line and "no space" in line and ".texprep-" not in line
    assert listing(out) == before
    assert leftovers(tiny) == []


def test_full_disk_mid_unwrap_keeps_the_old_glb(data_dir, tiny):
    out = tiny / "spot.glb"
    model = data_dir / "models" / "spot" / "spot_triangulated.obj"
    assert run("unwrap", model, "-o", out, "--method", "box").returncode == 0
    before = out.read_bytes()
    fill(tiny, 4 * 1024)
    line = one_error_line(run("unwrap", model, "-o", out, "--method", "spherical"))
    assert str(out) in line and "no space" in line
    assert out.read_bytes() == before
    assert leftovers(tiny) == []


@pytest.mark.slow
def test_read_only_target_is_refused_before_the_work(tmp_path):
    ro = tmp_path / "ro"
    _mount(ro, "size=64k", "ro")
    try:
        model = tmp_path / "tet.obj"
        model.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
        for args in (("unwrap", model, "-o", ro / "x.glb"), ("report", model, "-o", ro / "rep", "--no-figures"),
                     ("ingest", tmp_path, "-o", ro / "pack"), ("demo", "-o", ro / "demo")):
            line = one_error_line(run(*args))
            assert "read-only" in line and str(ro) in line, line
    finally:
        subprocess.run(["umount", "-l", str(ro)], timeout=30)


# --- killed runs ------------------------------------------------------------------------------

CHILD = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    import texprep.atomic as atomic

    target, point = Path(sys.argv[1]), sys.argv[2]
    die = lambda *a, **k: os.kill(os.getpid(), signal.SIGKILL)
    if point == "between-renames":  # a file system without RENAME_EXCHANGE: two renames
        atomic._exchange = lambda a, b: False
        real = os.rename
        def rename(a, b):
            real(a, b)
            if Path(b).name.endswith(".old"):
                die()
        atomic.os.rename = rename
    if point == "after-exchange":
        atomic._discard = die
    with atomic.atomic_dir(target) as tmp:
        (tmp / "new.txt").write_text("new")
        if point == "mid-write":
            die()
        if point == "live":
            print("ready", flush=True)
            sys.stdin.read()
""")


def kill_at(target: Path, point: str) -> None:
    res = subprocess.run([sys.executable, "-c", CHILD, str(target), point], capture_output=True, timeout=60)
    assert res.returncode == -signal.SIGKILL, res.stderr


@pytest.fixture
def old_output(tmp_path) -> Path:
    target = tmp_path / "out"
    with atomic_dir(target) as tmp:
        (tmp / "old.txt").write_text("old")
    return target


def test_killed_mid_write_leaves_the_old_output_and_a_marked_leftover(old_output):
    kill_at(old_output, "mid-write")
    assert listing(old_output) == {"old.txt": b"old"}
    assert len(leftovers(old_output.parent)) == 1
    recover(old_output)
    assert leftovers(old_output.parent) == [] and listing(old_output) == {"old.txt": b"old"}


def test_killed_between_two_renames_the_next_run_restores_the_old_output(old_output):
    kill_at(old_output, "between-renames")
    assert not old_output.exists()  # the dangerous moment: only .texprep-<id>.old is left
    assert any(name.endswith(".old") for name in leftovers(old_output.parent))
    recover(old_output)
    assert listing(old_output) == {"old.txt": b"old"}
    assert leftovers(old_output.parent) == []


def test_killed_after_the_exchange_keeps_the_new_output_and_cleans_the_old(old_output):
    kill_at(old_output, "after-exchange")
    assert (old_output / "new.txt").read_text() == "new"
    with atomic_dir(old_output) as tmp:  # the next run on that output cleans up first
        (tmp / "third.txt").write_text("3")
    assert listing(old_output) == {"third.txt": b"3"}
    assert leftovers(old_output.parent) == [] and not (old_output / MARKER).exists()


def test_the_next_cli_run_cleans_a_killed_runs_leftovers(tmp_path):
    raw = write_sample_pack(tmp_path / "raw", size=32)
    out = tmp_path / "out"
    kill_at(out, "mid-write")
    assert leftovers(tmp_path)
    res = run("ingest", raw, "-o", out)
    assert res.returncode == 0, res.stderr
    assert leftovers(tmp_path) == []


def test_an_unmarked_look_alike_is_never_deleted(old_output):
    fake = old_output.parent / ".texprep-0123456789ab.tmp"
    fake.mkdir()
    (fake / "mine.txt").write_text("not texprep's")
    kill_at(old_output, "mid-write")
    recover(old_output)
    assert (fake / "mine.txt").read_text() == "not texprep's"
    assert leftovers(old_output.parent) == [fake.name]


def test_a_live_runs_staging_is_left_alone(old_output):
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(old_output), "live"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        ready, _, _ = select.select([child.stdout], [], [], 60)  # never block forever on a stuck child
        assert ready and child.stdout.readline().strip() == b"ready"
        recover(old_output)  # another run starting on the same output
        staged = leftovers(old_output.parent)
        assert len(staged) == 1
        child.stdin.close()
        assert child.wait(timeout=60) == 0
    finally:
        if child.poll() is None:
            child.kill()
    assert listing(old_output) == {"new.txt": b"new"} and leftovers(old_output.parent) == []


def test_a_folder_where_a_file_should_be_is_named(tmp_path):
    target = tmp_path / "x.glb"
    target.mkdir()
    from texprep.atomic import write_bytes

    with pytest.raises(InputError, match="not a folder") as err:
        write_bytes(target, b"data")
    assert err.value.path == str(target)


def test_staging_names_do_not_grow_with_long_output_names(tmp_path):
    # a 250-byte name fits the file system; the staging folder beside it must fit too
    target = tmp_path / ("n" * 250)
    t0 = time.perf_counter()
    with atomic_dir(target) as tmp:
        (tmp / "a.txt").write_text("a")
    assert (target / "a.txt").read_text() == "a" and time.perf_counter() - t0 < 10


def test_a_file_added_during_the_run_stops_the_swap(tmp_path, monkeypatch):
    # the ownership check runs again just before the swap: a file dropped in meanwhile is kept
    import texprep.ingest.writer as writer

    raw = write_sample_pack(tmp_path / "raw", size=32)
    out = tmp_path / "out"
    ingest_pack(raw, out)
    real = writer._manifest

    def user_adds_a_file(*args, **kwargs):  # runs mid-ingest, while the maps are staged
        (out / "added.txt").write_text("mine")
        return real(*args, **kwargs)

    monkeypatch.setattr(writer, "_manifest", user_adds_a_file)
    with pytest.raises(InputError, match="did not write"):
        ingest_pack(raw, out, tile_size_m=2.0)
    assert (out / "added.txt").read_text() == "mine" and leftovers(tmp_path) == []


@pytest.mark.parametrize("exchange", [True, False])
def test_both_swap_paths_replace_whole_and_leave_nothing(tmp_path, monkeypatch, exchange):
    import texprep.atomic as atomic

    if not exchange:  # a file system without RENAME_EXCHANGE: two renames and a marked old folder
        monkeypatch.setattr(atomic, "_exchange", lambda a, b: False)
    target = tmp_path / "out"
    for text in ("one", "two"):
        with atomic.atomic_dir(target) as tmp:
            (tmp / f"{text}.txt").write_text(text)
            (tmp / "sub").mkdir()
            (tmp / "sub" / "x").write_text(text)
    assert listing(target) == {"two.txt": b"two", "sub/x": b"two"}
    assert leftovers(tmp_path) == []


@pytest.mark.slow
def test_full_disk_mid_demo_keeps_every_file_whole(tmp_path):
    # the demo is a batch: a full disk fails the cells (or the run record) it hits, in one line;
    # what the first demo wrote stays as it was and nothing half-written is left
    from texprep.demo import run_demo

    disk = tmp_path / "disk"
    _mount(disk, "size=4m")
    try:
        out = disk / "demo"
        run_demo(out, methods=("box",), models=("capsule",), report=False)
        before = {k: v for k, v in listing(out).items() if k.startswith(("glb/", "metrics/"))}
        fill(disk, 256 * 1024)  # room for part of a second demo, not all of it
        try:
            summary = run_demo(out, methods=("box", "spherical", "cylindrical"), models=("capsule",))
            errors = [r.get("error") or "" for r in summary["results"]]
            assert summary["exit_code"] == 4 and any("no space" in e for e in errors), errors
        except InputError as exc:
            assert "no space" in str(exc)
        after = listing(out)
        assert all(after.get(k) == v for k, v in before.items()) and leftovers(disk) == []
    finally:
        subprocess.run(["umount", "-l", str(disk)], timeout=30)
