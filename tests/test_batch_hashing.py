"""Batch input hashing reads only what ingest would read: regular files, by ingest's own pack scan.

A FIFO or a device in a pack must never be opened (a FIFO blocks forever, /dev/zero streams
forever). Each call runs in a daemon thread with a deadline, so a regression fails the test
instead of hanging the suite.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any

import pytest
from batch_stages import grid_plan

from texprep.batch import run_batch
from texprep.batch.hashing import clear_cache, content_hash, file_sha256, input_hashes
from texprep.errors import InputError
from texprep.ingest.source import open_pack
from texprep.samples.packs import write_sample_pack

DEADLINE_S = 20.0


def bounded(fn, *args) -> Any:
    """``fn(*args)`` in a daemon thread; fail the test if it has not returned in DEADLINE_S."""
    box: dict[str, Any] = {}

    def work() -> None:
        try:
            box["value"] = fn(*args)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test's thread
            box["error"] = exc

    thread = threading.Thread(target=work, daemon=True)
    thread.start()
    thread.join(DEADLINE_S)
    assert not thread.is_alive(), f"{fn.__name__} still running after {DEADLINE_S} s (it opened a FIFO or a device)"
    if "error" in box:
        raise box["error"]
    return box["value"]


@pytest.fixture(autouse=True)
def _fresh_cache():
    clear_cache()
    yield
    clear_cache()


@pytest.fixture
def pack(tmp_path) -> Path:
    return write_sample_pack(tmp_path / "tiles", size=16, name="tiles")


def test_a_fifo_in_a_pack_is_left_out_as_ingest_leaves_it_out(pack):
    before = content_hash(pack)
    os.mkfifo(pack / "tiles_rough_1k.png")
    os.symlink(pack / "tiles_rough_1k.png", pack / "link_to_fifo.png")  # inside the pack, to the FIFO
    after = bounded(content_hash, pack)
    assert after["sha256"] == before["sha256"] and after["files"] == before["files"]
    with open_pack(pack, 1 << 30) as (_, files):  # ingest's view of the same folder
        assert after["files"] == len(files)


def test_a_symlink_to_a_device_in_a_pack_is_refused_naming_it(pack):
    os.symlink("/dev/zero", pack / "tiles_ao_1k.png")
    with pytest.raises(InputError, match="symlink leads outside the pack") as info:
        bounded(content_hash, pack)
    assert str(pack / "tiles_ao_1k.png") in str(info.value)


def test_hidden_files_do_not_key_a_pack_since_ingest_never_reads_them(pack):
    before = content_hash(pack)["sha256"]
    (pack / ".DS_Store").write_bytes(b"finder noise")
    (pack / "__MACOSX").mkdir()
    (pack / "__MACOSX" / "x.png").write_bytes(b"fork")
    assert content_hash(pack)["sha256"] == before
    (pack / "notes.txt").write_text("a real file is part of the pack")
    assert content_hash(pack)["sha256"] != before


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_a_file_input_that_is_not_a_regular_file_is_one_line(tmp_path, kind):
    path = tmp_path / "model.obj"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "device":
        os.symlink("/dev/zero", path)
    else:
        path.mkdir()
    with pytest.raises(InputError, match="is not a regular file") as info:
        bounded(file_sha256, path)
    assert str(path) in str(info.value) and info.value.exit_code == 2


def test_input_hashes_name_the_input(tmp_path):
    fifo = tmp_path / "m.obj"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match=r"input 'model' is not a regular file \(a FIFO\)"):
        bounded(input_hashes, {"model": fifo})


@pytest.mark.slow
def test_a_batch_on_a_pack_with_a_fifo_and_a_device_link_finishes(data_dir, tmp_path):
    good = write_sample_pack(tmp_path / "good", size=16, name="good")
    os.mkfifo(good / "good_rough_1k.png")
    bad = write_sample_pack(tmp_path / "bad", size=16, name="bad")
    os.symlink("/dev/zero", bad / "bad_ao_1k.png")
    plan = grid_plan(tmp_path / "out", [data_dir / "models" / "sphere.ply"], ("box",), (good, bad))
    summary = bounded(lambda: run_batch(plan, workers=1))
    ok, failed = summary["cells"]
    assert ok["status"] == "ok", ok.get("error")
    assert failed["status"] == "failed" and "symlink leads outside the pack" in failed["error"]
    assert "\n" not in failed["error"] and "bad_ao_1k.png" in failed["error"]
