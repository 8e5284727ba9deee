"""Atomic outputs: a write that fails half-way leaves the previous output byte for byte.

Failures are injected mid-file two ways: in process, the GLB piece stream raises after a few
chunks have been written; in a child process, RLIMIT_FSIZE makes every write past N bytes
fail with EFBIG (CPython ignores SIGXFSZ), a disk that fails after some bytes, needing no root.
An in-place writer would leave the old output truncated or half-new, and these tests see it.
"""

from __future__ import annotations

import errno
import json
import os
import resource
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import trimesh

import texprep.gltf as gltf_mod
from texprep.errors import InputError
from texprep.samples.packs import write_sample_pack
from texprep.types import Asset, Mesh


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too) with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def staging_leftovers(*folders: Path) -> list[str]:
    """Staging folders (``.texprep-<id>.tmp`` / ``.old``) left in any of ``folders``."""
    return sorted(p.name for f in folders for p in f.iterdir()
                  if p.name.startswith(".texprep-") and p.name.endswith((".tmp", ".old")))


def texprep_limited(limit: int | None, *args: object, cwd: Path) -> subprocess.CompletedProcess:
    """`texprep ARGS` in a child whose writes fail with EFBIG once a file passes ``limit`` bytes."""
    def cap() -> None:
        if limit is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return subprocess.run(
        [sys.executable, "-m", "texprep", *map(str, args)], capture_output=True, text=True, cwd=cwd,
        preexec_fn=cap, env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"), timeout=300,
    )


def one_line(res: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    return lines[0]


@pytest.fixture(scope="module")
def ico(tmp_path_factory) -> Path:
    """ico3.obj (1280 faces, a ~45 kB .glb) and ico1.obj (80 faces, a ~4 kB .glb)."""
    root = tmp_path_factory.mktemp("write-models")
    trimesh.creation.icosphere(subdivisions=3).export(root / "ico3.obj")
    trimesh.creation.icosphere(subdivisions=1).export(root / "ico1.obj")
    return root


# --- in process: the GLB stream breaks after two chunks

def _asset() -> Asset:
    tm = trimesh.creation.icosphere(subdivisions=2)
    uv = np.asarray(tm.vertices[:, :2]) * 0.5 + 0.5
    return Asset(mesh=Mesh(tm.vertices, tm.faces, normals=tm.vertex_normals, uvs=uv, name="ico2"))


def test_write_glb_failing_mid_stream_keeps_the_old_file(tmp_path, monkeypatch):
    out = tmp_path / "ico2.glb"
    gltf_mod.write_glb(_asset(), out)
    before = out.read_bytes()
    real = gltf_mod._zero_stamped
    sent: list[int] = []

    class Breaking:  # the pieces, failing after two: for the writer (and the stamp's hash thread)
        def __init__(self, pieces):
            self.pieces = pieces

        def __getitem__(self, i):
            return self.pieces[i]

        def __iter__(self):
            writer = threading.current_thread() is threading.main_thread()
            for piece in self.pieces[:2]:
                if writer:
                    sent.append(len(piece))
                yield piece
            raise OSError(errno.ENOSPC, "No space left on device")

    def breaking(model, *args, **kwargs):
        pieces, at = real(model, *args, **kwargs)
        assert len(pieces) > 3  # so the failure really falls in the middle of the file
        return Breaking(pieces), at

    monkeypatch.setattr(gltf_mod, "_zero_stamped", breaking)
    with pytest.raises(InputError) as err:
        gltf_mod.write_glb(_asset(), out)
    assert len(sent) == 2
    assert str(err.value) == f"{out}: cannot write: no space left on the device"
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ico2.glb"]


# --- child process: the file system refuses bytes past a size (EFBIG)

def test_unwrap_glb_cut_short_keeps_the_old_glb(ico, tmp_path):
    out = tmp_path / "ico3.glb"
    assert texprep_limited(None, "unwrap", "ico3.obj", "--method", "box", "-o", out, cwd=ico).returncode == 0
    before = out.read_bytes()
    assert len(before) > 16_000
    res = texprep_limited(8_000, "unwrap", "ico3.obj", "--method", "spherical", "-o", out, cwd=ico)
    assert res.returncode == 2
    assert one_line(res) == f"error: {out}: cannot write: File too large"
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ico3.glb"]


@pytest.mark.slow
def test_report_cut_short_keeps_the_old_report(ico, tmp_path):
    out = tmp_path / "rep"
    assert texprep_limited(None, "report", "ico3.obj", "--methods", "box", "--no-figures", "-o", out, cwd=ico).returncode == 0
    before = tree(out)
    assert len(before["report.json"]) > 2_000
    res = texprep_limited(2_000, "report", "ico3.obj", "--methods", "box,spherical", "--no-figures", "-o", out, cwd=ico)
    assert res.returncode == 2
    assert one_line(res) == f"error: {out}: cannot write: File too large"
    assert tree(out) == before
    assert staging_leftovers(tmp_path, out) == []


@pytest.fixture
def ingested(tmp_path) -> tuple[Path, dict[str, bytes], subprocess.CompletedProcess]:
    """An ingested output, its files, and a second ingest that the size cap cut short."""
    raw = write_sample_pack(tmp_path / "raw", size=128)
    out = tmp_path / "ing"
    assert texprep_limited(None, "ingest", raw, "-o", out, "--tile-size-m", "2", cwd=tmp_path).returncode == 0
    before = tree(out)
    assert max(map(len, before.values())) > 3_000 > min(map(len, before.values()))  # fails mid-folder
    res = texprep_limited(3_000, "ingest", raw, "-o", out, "--tile-size-m", "3", cwd=tmp_path)
    return out, before, res


def test_ingest_cut_short_keeps_the_old_output(ingested, tmp_path):
    out, before, res = ingested
    assert tree(out) == before
    assert res.returncode == 2
    one_line(res)
    assert staging_leftovers(tmp_path, out) == []


def test_ingest_cut_short_names_the_output_not_the_source(ingested):
    out, _, res = ingested
    assert one_line(res).startswith(f"error: {out}")


RECIPE = """name = "w"
[inputs]
model = ["{models}/ico3.obj", "{models}/ico1.obj"]
[matrix]
method = ["box"]
[[stage]]
use = "load"
[[stage]]
use = "uv.{{method}}"
[[stage]]
use = "metrics"
file = "{{model}}_{{method}}.metrics.json"
[[stage]]
use = "export.glb"
"""


@pytest.fixture
def batch(ico, tmp_path) -> tuple[Path, Path, dict[str, bytes]]:
    recipe = tmp_path / "w.toml"
    recipe.write_text(RECIPE.format(models=ico))
    out = tmp_path / "b"
    res = texprep_limited(None, "run", recipe, "-o", out, "--workers", "1", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    return recipe, out, tree(out)


def test_batch_glb_cut_short_fails_that_cell_and_keeps_its_old_glb(batch, tmp_path):
    recipe, out, before = batch
    assert len(before["ico3_box.glb"]) > 20_000 > len(before["run.json"])
    res = texprep_limited(20_000, "run", recipe, "-o", out, "--workers", "1", "--no-resume",
                          "--set", "stage.2.tile_size=0.5", cwd=tmp_path)
    assert res.returncode == 4, res.stderr  # some cells failed
    assert one_line(res) == f"failed: ico3__box: {out / 'ico3_box.glb'}: cannot write: File too large"
    after = tree(out)
    assert after["ico3_box.glb"] == before["ico3_box.glb"]
    assert after["ico1_box.glb"] != before["ico1_box.glb"]  # the other cell did run, at tile size 0.5
    run = json.loads(after["run.json"])
    assert {c["id"]: c["status"] for c in run["cells"]} == {"ico3__box": "failed", "ico1__box": "ok"}
    assert staging_leftovers(tmp_path, out) == []


def test_run_json_cut_short_is_never_half_written(batch, tmp_path):
    recipe, out, before = batch
    res = texprep_limited(3_000, "run", recipe, "-o", out, "--workers", "1", "--no-resume",
                          "--set", "stage.2.tile_size=0.25", cwd=tmp_path)
    assert res.returncode == 2
    assert one_line(res) == f"error: {out / 'run.json'}: cannot write: File too large"
    after = tree(out)
    assert set(after) == set(before)
    run = json.loads(after["run.json"])  # whole: the old record or a complete newer one
    assert run["recipe"]["name"] == "w" and len(run["cells"]) == 2
    assert staging_leftovers(tmp_path, out) == []
