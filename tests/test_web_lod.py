"""MSFT_lod levels on the Stanford bunny (TEXPREP_DATA): error figures, seams intact, no UV flips."""

from __future__ import annotations

import numpy as np
import pytest
from gltf_validator import assert_valid
from python_deps import require_package

from texprep import registry
from texprep.context import RunContext
from texprep.gltf.read import Buffers, accessor, read_document
from texprep.metrics.charts import seam_vertex_count
from texprep.metrics.distortion import l2_and_flips

require_package("meshoptimizer")

RATIOS = (0.5, 0.25)


def levels(path):
    """[(positions, faces, uvs)] of level 0 and each MSFT_lod level, in the order of ``ids``."""
    doc, bin_chunk = read_document(path)
    buffers = Buffers(doc, bin_chunk, path)
    node = next(n for n in doc["nodes"] if "MSFT_lod" in n.get("extensions", {}))
    out = []
    for i in [doc["nodes"].index(node), *node["extensions"]["MSFT_lod"]["ids"]]:
        prim = doc["meshes"][doc["nodes"][i]["mesh"]]["primitives"][0]
        pos = accessor(doc, prim["attributes"]["POSITION"], buffers, path, "test")
        faces = accessor(doc, prim["indices"], buffers, path, "test")[:, 0].reshape(-1, 3)
        uvs = accessor(doc, prim["attributes"]["TEXCOORD_0"], buffers, path, "test")
        out.append((pos, faces, uvs))
    return doc, out


@pytest.fixture(scope="module")
def bunny_lods(data_dir, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lod")
    stages = [registry.make("load", path=data_dir / "models" / "stanford-bunny.obj"), registry.make("uv.box"),
              registry.make("export.web", name="bunny.glb", lod=RATIOS, textures="keep")]
    asset = registry.run(stages, None, RunContext(out_dir=tmp, isolate=False))
    return asset.outputs.glb, asset.outputs.web["lod"]


@pytest.mark.slow
def test_bunny_lods_are_validator_clean_and_reported(bunny_lods):
    path, report = bunny_lods
    assert_valid(path)
    assert [f["ratio"] for f in report] == list(RATIOS)
    for f in report:
        print(f"bunny LOD {f['ratio']}: {f['triangles']:,}/{f['triangles_before']:,} triangles, "
              f"Hausdorff {f['hausdorff']:.4g} ({f['hausdorff_fraction']:.3%} of the diagonal {f['diagonal']:.4g})")
        assert f["achieved_ratio"] <= f["ratio"] + 0.1  # seams are locked: a level may stop a little short
        assert 0 < f["hausdorff"] and f["hausdorff_fraction"] < 0.02  # under 2 % of the diagonal
    assert report[1]["triangles"] < report[0]["triangles"]
    assert report[1]["hausdorff"] >= report[0]["hausdorff"] * 0.5


@pytest.mark.slow
def test_bunny_lods_keep_every_seam_and_flip_nothing(bunny_lods):
    path, report = bunny_lods
    _, found = levels(path)
    (p0, f0, uv0), lods = found[0], found[1:]
    seams0 = seam_vertex_count(p0, uv0, f0)
    assert seams0 > 100  # box projection cuts the bunny: there are seams to keep
    base = l2_and_flips(p0, f0, uv0)
    for (p, f, uv), figures in zip(lods, report, strict=True):
        assert np.array_equal(p, p0)  # a level re-indexes level 0's vertices: nothing new
        assert len(f) == figures["triangles"]
        assert seam_vertex_count(p, uv, f) == seams0  # no seam vertex new, none lost
        m = l2_and_flips(p, f, uv)
        assert m["flipped_faces"] <= base["flipped_faces"]
        assert m["l2_stretch"] < base["l2_stretch"] * 1.25
        assert figures["uv"][0]["lod"]["flipped_faces"] == m["flipped_faces"]
