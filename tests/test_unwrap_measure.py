"""The unwrap summary's fast paths give exactly what the reference paths give (issue 12).

The measure runs on the uv stage's mesh in a thread beside tangents and export.glb; the box
hint projects a face sample as project() does a welded one and measures only its L2 and
flips; check_unwrappable stops at the first usable face; the seam count hashes (point id, u,
v); the unwrap command turns numpy's huge pages off.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from gltf_validator import problems, validate_many

from texprep import registry
from texprep.context import RunContext
from texprep.errors import InputError
from texprep.geometry.layout import as_written
from texprep.geometry.unwrap import project, weld_for_projection
from texprep.geometry.validate import (
    FIRST_CHUNK,
    _any_usable,
    _degenerate,
    _diag2,
    check_unwrappable,
)
from texprep.gltf import read_glb
from texprep.metrics.charts import seam_vertex_count
from texprep.metrics.distortion import measure
from texprep.types import Mesh
from texprep.unwrap_job import (
    WARN_FLIPPED,
    WARN_L2,
    _box_corners,
    _face_sample,
    _measure_written,
    _quality_warning,
    _run_and_measure,
    literal,
    unwrap_file,
    unwrap_stages,
)
from texprep.uv_options import uv_options

# (model, method): gazebo and max-planck warn (so the box hint runs), igea is sampled 1 in 3
CASES = [("gazebo.obj", "spherical"), ("max-planck.obj", "cylindrical"), ("spot/spot_triangulated.obj", "box"),
         ("suzanne.obj", "atlas"), ("igea.ply", "spherical")]


@pytest.fixture(scope="module")
def stepped(data_dir, tmp_path_factory):
    """Per case: the uv stage's asset, the final asset and the written glb (stages one by one)."""
    out = tmp_path_factory.mktemp("measure")
    rows = []
    for model, method in CASES:
        opts = uv_options(method)
        glb = out / f"{Path(model).stem}_{method}.glb"
        ctx = replace(RunContext(), out_dir=out, name_template=literal(glb.name))
        stages = unwrap_stages(data_dir / "models" / model, glb, opts)
        split = 1 + max(i for i, s in enumerate(stages) if s.name.startswith("uv."))
        projected = registry.run(stages[:split], None, ctx)
        final = registry.run(stages[split:], projected, ctx)
        rows.append((model, opts, projected, final, glb))
    return rows


def test_the_uv_stage_mesh_measures_as_the_written_one(stepped):
    split_somewhere = warned = 0
    for model, opts, projected, final, _ in stepped:
        aspect = float(final.texel_aspect)
        ours = _measure_written(projected, opts, aspect)
        reference = _measure_written(final, opts, aspect)  # the mesh as the .glb stores it
        assert ours == reference, model
        split_somewhere += final.mesh.n_vertices > projected.mesh.n_vertices  # tangents split vertices
        warned += reference[1] is not None and "--method box" in reference[1]
    assert split_somewhere >= 3 and warned >= 2  # the cases exercise the split and the box hint


def test_the_stepped_glbs_pass_the_validator(stepped):
    reports = validate_many([glb for *_, glb in stepped])
    assert [problems(r) for r in reports] == [[] for _ in stepped]


def test_the_box_hint_on_a_welded_sample_is_the_unwelded_one(stepped):
    strides = set()
    for model, _, projected, _, _ in stepped:
        sample, stride = _face_sample(Mesh(projected.mesh.positions, projected.mesh.indices))
        strides.add(stride)
        opts = uv_options("box", texel_aspect=1.5)
        lay = project(sample, opts)  # the reference: seams carried back onto the sample's vertices
        reference = measure(sample.positions[lay.vmapping], lay.indices, lay.uv, texel_aspect=1.5)
        welded = weld_for_projection(sample)[0]
        assert welded.n_vertices < sample.n_vertices, model  # the uv stage split seams: a real weld
        lay = project(welded, opts)
        assert measure(welded.positions[lay.vmapping], lay.indices, lay.uv, texel_aspect=1.5) == reference, model
    assert strides >= {1, 3}


def _reference_warning(mesh: Mesh, metrics: dict, options, aspect: float) -> str | None:
    """The box hint by the reference path: weld the sample, project() it, measure() all of it."""
    flipped, l2 = metrics["flipped_faces"] / max(metrics["faces"], 1), metrics["l2_stretch"]
    bad = ([f"L2 stretch {l2:.3g}"] if l2 > WARN_L2 else []) + (
        [f"{metrics['flipped_faces']} flipped faces ({flipped:.1%})"] if flipped > WARN_FLIPPED else [])
    if not bad:
        return None
    hint = "try --method xatlas"
    if options.method not in ("box", "xatlas"):
        try:
            sample, stride = _face_sample(mesh)
            sample = weld_for_projection(sample)[0]
            lay = project(sample, uv_options("box", texel_aspect=aspect))
            box = measure(sample.positions[lay.vmapping], lay.indices, lay.uv, texel_aspect=aspect)
            if box["l2_stretch"] <= WARN_L2 and box["flipped_faces"] <= WARN_FLIPPED * box["faces"]:
                flipped = f"{box['flipped_faces']} flipped" + (f", from 1 face in {stride}" if stride > 1 else "")
                hint = f"try --method box (L2 {box['l2_stretch']:.3g}, {flipped}) or xatlas"
        except InputError:
            pass
    return f"warning: {' and '.join(bad)}: {hint}"


def test_the_box_hint_is_the_reference_paths(stepped):
    from texprep.metrics.distortion import l2_and_flips

    hinted = 0
    for model, opts, projected, _, _ in stepped:
        bare = Mesh(projected.mesh.positions, projected.mesh.indices)
        sample = _face_sample(bare)[0]
        for aspect in (1.0, 1.5):
            box = uv_options("box", texel_aspect=aspect)
            welded = weld_for_projection(sample)[0]
            lay = project(welded, box)
            want = measure(welded.positions[lay.vmapping], lay.indices, lay.uv, texel_aspect=aspect)
            got = l2_and_flips(*_box_corners(sample, 1.0, aspect), texel_aspect=aspect)
            assert got == {k: want[k] for k in ("l2_stretch", "flipped_faces", "faces")}, (model, aspect)
            metrics = _measure_written(projected, opts, aspect)[0]
            warning = _quality_warning(bare, metrics, opts, aspect)
            assert warning == _reference_warning(bare, metrics, opts, aspect), (model, aspect)
            hinted += warning is not None and "--method box" in warning
    assert hinted >= 4


@pytest.mark.parametrize("model, method", [("gazebo.obj", "spherical"), ("stanford-bunny.obj", "spherical"),
                                           ("max-planck.obj", "cylindrical"), ("suzanne.obj", "box")])
def test_the_line_measure_prints_the_full_measures_line(data_dir, tmp_path, model, method):
    """measure="line" (the plain command) computes only the line's figures: the same line and
    warnings as the full measure, the same glb, no metrics."""
    full = unwrap_file(data_dir / "models" / model, tmp_path / "a.glb", uv_options(method))
    line = unwrap_file(data_dir / "models" / model, tmp_path / "b.glb", uv_options(method), measure="line")
    assert line["line"] == full["line"].replace("a.glb", "b.glb") and line["warnings"] == full["warnings"]
    assert line["metrics"] is None and full["metrics"]["l2_stretch"] > 0
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()
    with pytest.raises(InputError, match="measure must be one of"):
        unwrap_file(data_dir / "models" / model, tmp_path / "c.glb", uv_options(method), measure="some")


def test_unwrap_file_reports_the_metrics_of_the_glb_it_wrote(data_dir, tmp_path):
    out = tmp_path / "gazebo.glb"
    s = unwrap_file(data_dir / "models" / "gazebo.obj", out, uv_options("spherical"))
    assert s["metrics"] == measure(read_glb(out))
    assert "try --method box (L2 1.01, 0 flipped) or xatlas" in s["line"]
    assert s["vertices"] == read_glb(out).n_vertices > s["source_vertices"]
    assert problems(validate_many([out])[0]) == []


def test_a_failing_stage_after_the_uv_one_still_fails_cleanly(data_dir, tmp_path):
    # export.glb cannot write under a regular file: the runner's output check says so before any
    # stage runs (the measure tap never starts)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    out = blocker / "x.glb"
    stages = unwrap_stages(data_dir / "models" / "gazebo.obj", out, uv_options("spherical"))
    ctx = replace(RunContext(), out_dir=blocker, name_template=literal(out.name))
    with pytest.raises(InputError, match="parent is a file"):
        _run_and_measure(stages, uv_options("spherical"), ctx)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


# ---------------------------------------------------------------- check_unwrappable
def _strip(n_faces: int, good: list[int]) -> Mesh:
    """n_faces faces, all repeated-index or zero-area except those in ``good``."""
    pos = np.zeros((n_faces + 3, 3))
    pos[:n_faces, 0] = np.arange(n_faces)  # collinear points: zero area
    pos[n_faces:] = [[0, 1, 0], [0, 0, 1], [1e3, 1e3, 1e3]]  # the last is unused
    idx = np.stack([np.arange(n_faces), np.roll(np.arange(n_faces), -1), np.roll(np.arange(n_faces), -2)], 1)
    idx[::3, 2] = idx[::3, 1]  # every third face also repeats an index
    for f in good:
        idx[f] = [f, n_faces, n_faces + 1]
    return Mesh(pos, idx)


@pytest.mark.parametrize("good", [[], [0], [FIRST_CHUNK - 1], [FIRST_CHUNK], [9 * FIRST_CHUNK],
                                  [9 * FIRST_CHUNK - 1], [20000 - 1], [5, 19000]])
def test_the_early_exit_check_agrees_with_every_face(good):
    mesh = _strip(20000, good)
    every = not _degenerate(mesh.positions, mesh.indices).all()
    assert _any_usable(mesh.positions, mesh.indices) == every == bool(good)
    if good:
        check_unwrappable(mesh)
    else:
        with pytest.raises(InputError, match="all 20000 faces are degenerate"):
            check_unwrappable(mesh, "strip.obj")


def test_a_tiny_face_is_degenerate_against_the_whole_bounding_box():
    # the far unused vertex sets the box: a face of area 1e-3 is below 1e-12 of its diagonal^2
    mesh = _strip(3000, [2999])
    small = mesh.replace(positions=np.vstack([mesh.positions[:-1], [[1e10, 0, 0]]]))
    assert not _any_usable(small.positions, small.indices)
    assert _degenerate(small.positions, small.indices).all()


def test_the_bounding_box_diagonal_is_ptp():
    rng = np.random.default_rng(7)
    for n in (1, 2, 17, 5000):
        p = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-6, 6, size=3) - rng.uniform(-1e3, 1e3, size=3)
        assert _diag2(p) == float(np.sum(np.ptp(p, axis=0) ** 2))
    assert _diag2(np.zeros((0, 3))) == 0.0


# ---------------------------------------------------------------- the command's process
PAGES = """
import sys
import numpy as np
from texprep.cli import main
sys.argv = ["texprep", *sys.argv[1:]]
try:
    main()
except SystemExit:
    pass
print(np._core.multiarray._get_madvise_hugepage())
"""


@pytest.mark.parametrize("env, want", [({}, "False"), ({"NUMPY_MADVISE_HUGEPAGE": "1"}, "True")])
def test_the_command_line_turns_off_huge_pages_unless_told(data_dir, tmp_path, env, want):
    base = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    args = ["unwrap", str(data_dir / "models" / "gazebo.obj"), "-o", str(tmp_path / "g.glb"), "--json"]
    got = subprocess.run([sys.executable, "-c", PAGES, *args], capture_output=True, text=True, timeout=120,
                         check=True, env={**base, **env})
    *summary, pages = got.stdout.strip().splitlines()
    assert pages == want
    assert json.loads("\n".join(summary))["triangles"] == 730


# ---------------------------------------------------------------- the seam count
def _seams_by_five_columns(positions, uv, indices) -> int:
    """The definition: distinct (x, y, z, u, v) minus distinct (x, y, z) over used vertices."""
    used = np.unique(indices)
    rows = np.column_stack([positions[used], uv[used]]) + 0.0  # -0.0 is 0.0
    return len(np.unique(rows, axis=0)) - len(np.unique(rows[:, :3], axis=0))


def test_the_seam_count_is_the_five_column_definition(stepped):
    rng = np.random.default_rng(3)
    for trial in range(200):  # few distinct values: many shared positions and UVs, signed zeros
        n = int(rng.integers(1, 300))
        pos = rng.integers(-2, 3, size=(n, 3)) * rng.choice([1.0, -1.0], size=(n, 3))
        uv = rng.integers(0, 3, size=(n, 2)) * rng.choice([1.0, -1.0], size=(n, 2))
        idx = rng.integers(0, n, size=(int(rng.integers(1, 200)), 3))
        if trial % 4 == 0:  # every vertex used (the count's no-copy path)
            idx = rng.permutation(np.resize(np.arange(n), 3 * n)).reshape(-1, 3)
        assert seam_vertex_count(pos, uv, idx) == _seams_by_five_columns(pos, uv, idx), trial
    for model, _, projected, _, _ in stepped:  # real layouts, every vertex used
        m = projected.mesh
        pos, uv = as_written(m.positions, m.uvs)
        assert seam_vertex_count(pos, uv, m.indices) == _seams_by_five_columns(pos, uv, m.indices), model
