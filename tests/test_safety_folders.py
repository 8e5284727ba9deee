"""Issue #7, folder outputs: ingest, report and demo replace only a folder texprep proves its own.

Ownership = ``.texprep-output.json`` listing every file texprep wrote with its sha256; files not
listed are never deleted, edited ones only with --overwrite (docs/safety.md).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from test_safety_outputs import one_error_line, run

from texprep.errors import InputError
from texprep.ingest import ingest_pack
from texprep.ownership import RECORD, read_record
from texprep.samples.packs import write_sample_pack

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


def listing(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def raw(tmp_path) -> Path:
    return write_sample_pack(tmp_path / "raw", size=32)


def test_ingest_record_lists_exactly_what_it_wrote(raw, tmp_path):
    out = tmp_path / "out"
    ingest_pack(raw, out)
    record = read_record(out)
    assert record["command"] == "ingest"
    assert set(record["files"]) == set(listing(out)) - {RECORD}
    assert "material.json" in record["files"]


def test_ingest_refuses_a_folder_holding_a_foreign_file_even_with_overwrite(raw, tmp_path):
    out = tmp_path / "out"
    ingest_pack(raw, out)
    (out / "notes.txt").write_text("mine")
    before = listing(out)
    for overwrite in (False, True):
        with pytest.raises(InputError, match="did not write") as err:
            ingest_pack(raw, out, tile_size_m=2.0, overwrite=overwrite)
        assert err.value.path == str(out / "notes.txt")
    assert listing(out) == before


def test_ingest_replaces_its_own_output_but_an_edited_map_needs_overwrite(raw, tmp_path):
    out = tmp_path / "out"
    first = ingest_pack(raw, out)
    again = ingest_pack(raw, out, tile_size_m=2.0)  # ours, unedited: replaced whole
    assert again.manifest["status"] == "written" and again.tile_size_m == 2.0
    edited = first.maps["albedo"].path
    edited.write_bytes(edited.read_bytes() + b"\0")
    with pytest.raises(InputError, match="--overwrite") as err:
        ingest_pack(raw, out, tile_size_m=3.0)
    assert err.value.path == str(edited)
    assert ingest_pack(raw, out, tile_size_m=3.0, overwrite=True).tile_size_m == 3.0


def test_ingest_output_of_an_older_texprep_is_still_recognised(raw, tmp_path):
    # before records, material.json listed every map with its sha256: that is proof too
    out = tmp_path / "out"
    ingest_pack(raw, out)
    (out / RECORD).unlink()
    assert ingest_pack(raw, out, tile_size_m=2.0).manifest["status"] == "written"
    assert read_record(out) is not None


def test_report_never_writes_into_a_users_folder(data_dir, tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "index.html").write_text("<p>my site</p>")
    (site / "report.md").write_text("my notes")
    before = listing(site)
    model = data_dir / "models" / "suzanne.obj"
    for extra in ((), ("--overwrite",)):
        line = one_error_line(run("report", model, "-o", site, "--methods", "box", "--no-figures", *extra))
        assert "did not write" in line and str(site) in line
    assert listing(site) == before


def test_report_is_replaced_whole_on_a_rerun(data_dir, tmp_path):
    out = tmp_path / "rep"
    models = data_dir / "models"
    res = run("report", models / "suzanne.obj", models / "sphere.ply", "-o", out, "--methods", "box")
    assert res.returncode == 0, res.stderr
    assert any("sphere" in name for name in listing(out))
    res = run("report", models / "suzanne.obj", "-o", out, "--methods", "box")
    assert res.returncode == 0, res.stderr
    names = set(listing(out))
    assert not any("sphere" in name for name in names)  # the old run's images went with it
    assert names - {RECORD} == set(read_record(out)["files"])
    assert json.loads((out / "report.json").read_text())["summary"]["models"] == 1


def test_report_with_an_edited_file_needs_overwrite(data_dir, tmp_path):
    out = tmp_path / "rep"
    model = data_dir / "models" / "suzanne.obj"
    assert run("report", model, "-o", out, "--methods", "box", "--no-figures").returncode == 0
    (out / "report.md").write_text("my edits")
    line = one_error_line(run("report", model, "-o", out, "--methods", "box", "--no-figures"))
    assert str(out / "report.md") in line and "--overwrite" in line
    assert (out / "report.md").read_text() == "my edits"
    res = run("report", model, "-o", out, "--methods", "box", "--no-figures", "--overwrite")
    assert res.returncode == 0, res.stderr
    assert (out / "report.md").read_text() != "my edits"


def test_report_output_holding_its_model_is_refused(tmp_path):
    folder = tmp_path / "work"
    folder.mkdir()
    model = folder / "tet.obj"
    model.write_text(TRI)
    line = one_error_line(run("report", model, "-o", folder, "--methods", "box", "--no-figures", "--overwrite"))
    assert "input" in line and str(folder) in line
    assert model.read_text() == TRI


def test_one_commands_folder_is_not_anothers_without_overwrite(raw, data_dir, tmp_path):
    out = tmp_path / "out"
    ingest_pack(raw, out)
    line = one_error_line(run("report", data_dir / "models" / "suzanne.obj", "-o", out, "--methods", "box", "--no-figures"))
    assert "ingest output" in line and "--overwrite" in line
    res = run("report", data_dir / "models" / "suzanne.obj", "-o", out, "--methods", "box", "--no-figures", "--overwrite")
    assert res.returncode == 0, res.stderr
    assert read_record(out)["command"] == "report" and not (out / "material.json").exists()


@pytest.mark.slow
def test_the_demo_folder_is_a_batch_folder_that_keeps_a_users_files(tmp_path):
    # the demo is its recipe (run_batch): texprep replaces only the files it proves its own
    # (run.json, the glb stamp), swaps report/ and sample-pack/ whole, and leaves a user's alone
    from texprep.demo import run_demo

    out = tmp_path / "demo"
    assert run_demo(out, methods=("box",), models=("capsule",))["exit_code"] == 0
    assert read_record(out / "report")["command"] == "report"
    assert read_record(out / "sample-pack")["command"] == "ingest"
    (out / "mine.txt").write_text("x")
    assert run_demo(out, methods=("spherical",), models=("capsule",))["exit_code"] == 0
    assert (out / "glb" / "capsule_spherical.glb").is_file() and (out / "mine.txt").read_text() == "x"
    (out / "report" / "notes.txt").write_text("mine")  # a user's file in a folder texprep swaps whole
    with pytest.raises(InputError, match="did not write"):
        run_demo(out, methods=("box",), models=("capsule",), overwrite=True)
    assert (out / "report" / "notes.txt").read_text() == "mine"


def test_folder_outputs_get_normal_permissions(raw, tmp_path):
    old = os.umask(0o022)
    try:
        out = tmp_path / "out"
        ingest_pack(raw, out)
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o755
    assert {p.stat().st_mode & 0o777 for p in out.iterdir()} == {0o644}


def test_symlinked_folder_entries_are_foreign(raw, tmp_path):
    out = tmp_path / "out"
    ingest_pack(raw, out)
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "precious.txt").write_text("x")
    (out / "link").symlink_to(keep)
    with pytest.raises(InputError, match="did not write"):
        ingest_pack(raw, out, tile_size_m=2.0, overwrite=True)
    assert (keep / "precious.txt").read_text() == "x" and (out / "link").is_symlink()
    shutil.rmtree(keep)


def test_non_utf8_folder_names_work_or_give_one_line(raw, tmp_path):
    base = os.fsencode(tmp_path)
    named = Path(os.fsdecode(base + b"/caf\xff"))  # only the output's own name: staged as ASCII
    res = run("ingest", raw, "-o", named)
    assert res.returncode == 0, res.stderr
    assert "caf\\xff" in res.stdout and read_record(named)["command"] == "ingest"
    parent = Path(os.fsdecode(base + b"/d\xffir"))
    parent.mkdir()
    line = one_error_line(run("ingest", raw, "-o", parent / "out"))
    assert "d\\xffir" in line and "UTF-8" in line
    assert list(parent.iterdir()) == []


def test_an_os_error_anywhere_is_one_line_exit_2(tmp_path, capsys):
    # the CLI's last line of defence: an OSError no writer translated is the environment, not a bug
    import typer

    from texprep.cli.app import handle_errors

    missing = tmp_path / "gone" / "file.bin"

    @handle_errors
    def command() -> None:
        missing.read_bytes()

    with pytest.raises(typer.Exit) as err:
        command()
    assert err.value.exit_code == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(missing) in lines[0] and "internal" not in lines[0]


def test_the_current_folder_is_never_swapped_away(data_dir, tmp_path):
    work = tmp_path / "empty"
    work.mkdir()
    line = one_error_line(run("report", data_dir / "models" / "suzanne.obj", "-o", ".", "--methods", "box",
                              "--no-figures", cwd=work))
    assert "current folder" in line
    assert list(work.iterdir()) == []


def test_a_folder_name_that_looks_like_markup_prints(raw, tmp_path):
    out = tmp_path / "x[bold]y[/]"
    res = run("ingest", raw, "-o", out)
    assert res.returncode == 0, res.stderr
    assert str(out) in res.stdout and read_record(out)["command"] == "ingest"
