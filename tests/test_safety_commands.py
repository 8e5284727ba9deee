"""Commands' outputs and inputs in ingest, gltf, report and demo: refusals in one line, folders kept."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from texprep.cli.app import app
from texprep.errors import InputError
from texprep.ingest import imageio, ingest_pack


def _png(path: Path, arr: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    return imageio.write(path, arr)


def _pack(root: Path) -> Path:
    rng = np.random.default_rng(1)
    _png(root / "tiny_diff.png", rng.integers(0, 255, (8, 8, 3), dtype=np.uint8))
    _png(root / "tiny_rough.png", rng.integers(0, 255, (8, 8), dtype=np.uint8))
    return root


def test_output_equal_to_pack_is_refused_and_sources_kept(tmp_path):
    pack = _pack(tmp_path / "pack")
    before = sorted(p.name for p in pack.iterdir())
    for out in (pack, tmp_path):  # the pack itself, or a folder that contains it
        with pytest.raises(InputError, match="replace the pack"):
            ingest_pack(pack, out)
        assert sorted(p.name for p in pack.iterdir()) == before


def test_output_that_is_a_file_is_refused(tmp_path):
    pack = _pack(tmp_path / "pack")
    afile = tmp_path / "f.txt"
    afile.write_text("keep me")
    with pytest.raises(InputError, match="not a file"):
        ingest_pack(pack, afile)
    with pytest.raises(InputError, match="parent is a file"):
        ingest_pack(pack, afile / "sub")
    assert afile.read_text() == "keep me"


def test_output_inside_pack_reruns(tmp_path):
    pack = _pack(tmp_path / "pack")
    first = ingest_pack(pack, pack / "out")
    again = ingest_pack(pack, pack / "out")  # its own outputs are not new candidates
    assert again.manifest["status"] == "unchanged"
    assert again.manifest["fingerprint"] == first.manifest["fingerprint"]
    third = ingest_pack(pack, pack / "out", tile_size_m=2.0)
    assert third.manifest["status"] == "written" and third.tile_size_m == 2.0


def test_stale_manifest_is_rewritten(tmp_path):
    pack = _pack(tmp_path / "pack")
    out = tmp_path / "out"
    out.mkdir()
    (out / "material.json").write_text('{"format": "texprep.material/0", "maps": {}}')
    result = ingest_pack(pack, out)
    assert result.manifest["status"] == "written"
    assert json.loads((out / "material.json").read_text())["format"] == "texprep.material/1"


def test_broken_manifest_is_not_proof_of_ownership(tmp_path):
    # a file named material.json is not texprep's just by its name (issue #7): kept, exit 2
    pack = _pack(tmp_path / "pack")
    out = tmp_path / "out"
    out.mkdir()
    (out / "material.json").write_text("{broken")
    with pytest.raises(InputError, match="did not write"):
        ingest_pack(pack, out)
    assert (out / "material.json").read_text() == "{broken"


@pytest.mark.parametrize("bad", [float("inf"), float("nan"), -1.0])
def test_tile_size_must_be_finite_positive(tmp_path, bad):
    with pytest.raises(InputError, match="tile_size_m must be positive"):
        ingest_pack(_pack(tmp_path / "pack"), tmp_path / "out", tile_size_m=bad)
    assert not (tmp_path / "out").exists()


def test_arm_resampled_is_relative_to_the_arm_not_the_albedo(tmp_path):
    root = tmp_path / "pack"
    _png(root / "s_diff.png", np.zeros((32, 64, 3), np.uint8))  # larger than the ARM parts
    _png(root / "s_ao.png", np.full((16, 32), 200, np.uint8))
    _png(root / "s_rough.png", np.full((16, 32), 100, np.uint8))
    arm = ingest_pack(root, tmp_path / "out").manifest["maps"]["arm"]
    assert (arm["width"], arm["height"]) == (32, 16)
    assert arm["resampled"] == []


def test_float_albedo_alpha_is_not_srgb_encoded(tmp_path):
    px = np.zeros((4, 4, 4), np.float32)
    px[..., :3], px[..., 3] = 0.2, 0.5
    _png(tmp_path / "pack" / "e_diff.exr", px)
    result = ingest_pack(tmp_path / "pack", tmp_path / "out")
    arr, _ = imageio.read(result.maps["albedo"].path)
    assert arr[0, 0, 3] == 128  # linear 0.5, not sRGB-encoded (188)
    assert arr[0, 0, 0] == 124  # colour is sRGB-encoded


def test_cli_ingest_bad_outputs_exit_2_one_line(tmp_path):
    pack = _pack(tmp_path / "pack")
    afile = tmp_path / "f.txt"
    afile.write_text("x")
    runner = CliRunner()
    for args in (["-o", str(pack)], ["-o", str(afile)], ["-o", str(afile / "a")],
                 ["-o", str(tmp_path / "o"), "--max-pixels", "0"]):
        res = runner.invoke(app, ["ingest", str(pack), *args])
        assert res.exit_code == 2, (args, res.output)
        assert "Traceback" not in res.output and "internal" not in res.output
    assert not (tmp_path / "o").exists()


def test_read_glb_truncated_is_input_error(tmp_path):
    from texprep.gltf import read_glb

    short = tmp_path / "short.glb"
    short.write_bytes(b"glTF\x02\x00")
    with pytest.raises(InputError, match="truncated"):
        read_glb(short)


def test_report_output_under_a_file_exit_2(tmp_path):
    from texprep.report import run_report

    model = tmp_path / "tri.obj"
    model.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    afile = tmp_path / "f.txt"
    afile.write_text("x")
    with pytest.raises(InputError, match="parent is a file"):
        run_report([model], afile / "rep", "box", figures=False)


def test_report_cli_error_is_exactly_one_stderr_line(tmp_path):
    import subprocess
    import sys

    model = tmp_path / "flat.obj"
    model.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    res = subprocess.run(
        [sys.executable, "-m", "texprep", "report", str(model), "-o", str(tmp_path / "r"),
         "--no-figures", "--methods", "box"],
        capture_output=True, text=True, timeout=60,
    )
    assert res.returncode == 2
    assert res.stderr.splitlines() == [res.stderr.strip()] and res.stderr.startswith("error:")
    assert not (tmp_path / "r").exists()


def test_demo_output_file_is_input_error_and_raw_pack_is_fresh(tmp_path, monkeypatch):
    from texprep import demo

    afile = tmp_path / "f.txt"
    afile.write_text("x")
    with pytest.raises(InputError, match="must be a folder"):
        demo.run_demo(afile, methods=("box",), models=("capsule",))
    out = tmp_path / "demo"
    demo.run_demo(out, methods=("box",), models=("capsule",))
    raw = out / "sample-pack-raw"
    stray = next(raw.glob("*_nor_dx_*.png"))
    extra = raw / stray.name.replace("nor_dx", "nor_gl")
    shutil.copyfile(stray, extra)  # a file texprep did not write: refused and kept (issue #7)
    with pytest.raises(InputError, match="did not write"):
        demo.run_demo(out, methods=("box",), models=("capsule",))
    assert extra.exists()
    extra.unlink()
    summary = demo.run_demo(out, methods=("box",), models=("capsule",))
    assert not list(raw.glob("*_nor_gl_*"))
    manifest = json.loads(Path(summary["pack"]["manifest"]).read_text())
    assert manifest["maps"]["normal"]["source_convention"] == "dx"


def test_ingest_never_replaces_an_unrelated_folder(tmp_path):
    import pytest

    from texprep.errors import InputError
    from texprep.ingest import ingest_pack
    from texprep.samples.packs import write_sample_pack

    raw = write_sample_pack(tmp_path / "raw", size=32)
    docs = tmp_path / "Documents"
    docs.mkdir()
    (docs / "thesis.tex").write_text("precious")
    with pytest.raises(InputError, match="not a texprep ingest output"):
        ingest_pack(raw, docs)
    assert (docs / "thesis.tex").read_text() == "precious"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert ingest_pack(raw, empty).manifest["status"] == "written"  # an empty folder is fine
    assert ingest_pack(raw, empty, tile_size_m=2.0).manifest["status"] == "written"  # ours: rewritten


def test_report_never_replaces_someone_elses_images_folder(data_dir, tmp_path):
    import pytest

    from texprep.errors import InputError
    from texprep.report import run_report

    out = tmp_path / "site"
    (out / "images").mkdir(parents=True)
    (out / "images" / "holiday.png").write_bytes(b"png")
    with pytest.raises(InputError, match="images/"):
        run_report([data_dir / "models" / "suzanne.obj"], out, ["box"])
    assert (out / "images" / "holiday.png").exists()
