"""The report's advice (texprep.report.best, .renders): UV overlap is a defect only when the
material does not tile, the rule that applied is named, and the pbr frames wear the pack."""

from __future__ import annotations

import jsonschema
import numpy as np
import pytest
from PIL import Image
from scipy.ndimage import laplace

from texprep.report import load_schema
from texprep.report.best import (
    COLUMNS,
    OVERLAP_LIMIT,
    OVERLAP_RULES,
    best_per_column,
    defects,
    overlap_rule,
    recommend,
)
from texprep.report.markdown import table_rows

# the demo bust's figures from issue 22: atlas and box fold charts over each other
DEMO = {
    "atlas": {"l2_stretch": 1.003, "flipped_faces": 0, "faces": 1000, "uv_overlap": 0.51, "charts": 12,
              "packing_efficiency": 1.4},
    "box": {"l2_stretch": 1.09, "flipped_faces": 0, "faces": 1000, "uv_overlap": 0.96, "charts": 6,
            "packing_efficiency": 1.9},
    "cylindrical": {"l2_stretch": 1.378, "flipped_faces": 0, "faces": 1000, "uv_overlap": 0.0, "charts": 1,
                    "packing_efficiency": 0.7},
}
ORDER = ["atlas", "box", "cylindrical"]


def test_overlap_is_a_defect_for_a_unique_texture_and_free_on_a_tiling_pack():
    unique = recommend(DEMO, ORDER, "unique")
    tiling = recommend(DEMO, ORDER, "tiling")
    assert unique["method"] == "cylindrical" and unique["overlap_rule"] == "unique"
    assert tiling["method"] == "atlas" and tiling["overlap_rule"] == "tiling"  # the lowest L2 wins
    assert tiling["score"] == pytest.approx(1.003) and "the pack tiles" in tiling["reason"]
    assert "uv_overlap" in defects(DEMO["box"]) and defects(DEMO["box"], "tiling") == {}
    # the clean-only columns rank every flip-free cell under the tiling rule
    assert best_per_column(DEMO, "tiling")["charts"] == ["cylindrical"]
    assert best_per_column(DEMO, "tiling")["packing_efficiency"] == ["box"]
    assert best_per_column(DEMO, "unique")["packing_efficiency"] == ["cylindrical"]
    flipped = {**DEMO, "atlas": {**DEMO["atlas"], "flipped_faces": 300}}
    assert recommend(flipped, ORDER, "tiling")["method"] == "box"  # flips stay a defect under both rules


def test_which_rule_applies():
    assert overlap_rule(None) == "unique"
    assert overlap_rule({"name": "metal_plate", "tiles": True}) == "tiling"
    assert overlap_rule({"name": "metal_plate"}) == "tiling"  # a texture pack tiles
    assert overlap_rule({"name": "helmet", "tiles": False}) == "unique"  # a glb's own atlas
    assert overlap_rule({"name": "metal_plate", "tiles": True}, baking=True) == "unique"
    with pytest.raises(ValueError):
        recommend(DEMO, ORDER, "sometimes")


@pytest.mark.slow
def test_a_report_with_a_tiling_pack_names_its_rule_and_wears_the_pack(data_dir, tmp_path):
    from texprep.report.run import run_report

    model = data_dir / "models" / "spot" / "spot_triangulated.obj"
    pack = data_dir / "textures" / "metal_plate"
    kw = dict(methods="box,cylindrical", figures=False, renders=True)
    with_pack = run_report([model], tmp_path / "a", pack=pack, **kw)
    without = run_report([model], tmp_path / "b", tile_size=with_pack["options"]["tile_size"], **kw)
    for rep in (with_pack, without):
        jsonschema.Draft202012Validator(load_schema()).validate(rep)
    assert with_pack["overlap_rule"] == {"rule": "tiling", "text": OVERLAP_RULES["tiling"]}
    assert without["overlap_rule"]["rule"] == "unique"
    row_a, row_b = with_pack["models"][0], without["models"][0]
    cells = {c["method"]: c["metrics"] for c in row_a["cells"]}
    assert cells["box"]["uv_overlap"] > OVERLAP_LIMIT  # box folds spot's charts over each other
    lowest = min(cells, key=lambda m: cells[m]["l2_stretch"])
    assert row_a["recommendation"]["method"] == lowest and row_a["recommendation"]["overlap_rule"] == "tiling"
    assert row_b["recommendation"]["overlap_rule"] == "unique"
    col = [path for path, _l, _b in COLUMNS].index("uv_overlap")
    overlap_state = {r[0]: r[1][col][1] for r in table_rows(row_a)}
    assert overlap_state["box"] != "warn" and dict((r[0], r[1][col][1]) for r in table_rows(row_b))["box"] == "warn"
    # the pbr frames wear metal_plate: the model is no longer a uniform white
    assert with_pack["renders"]["material"] and without["renders"]["material"] is None
    shot_a = np.asarray(Image.open(tmp_path / "a" / row_a["cells"][0]["renders"]["pbr"])).astype(float)
    shot_b = np.asarray(Image.open(tmp_path / "b" / row_b["cells"][0]["renders"]["pbr"])).astype(float)
    assert shot_a.shape == shot_b.shape
    detail = [np.abs(laplace(s.mean(axis=2))).mean() for s in (shot_a, shot_b)]  # the plate's tread
    assert detail[0] > 2 * detail[1], detail
