"""File-name recognition: Poly Haven, ambientCG (new and old) and generic names."""

from __future__ import annotations

import pytest

from texprep.ingest import MAP_TOKENS, parse_name
from texprep.ingest.naming import ROLES


@pytest.mark.parametrize(
    ("name", "slug", "role", "conv", "res"),
    [
        ("wood_cabinet_worn_long_arm_1k.jpg", "wood_cabinet_worn_long", "arm", None, "1k"),
        ("wood_cabinet_worn_long_nor_gl_1k.png", "wood_cabinet_worn_long", "normal", "gl", "1k"),
        ("rock_wall_08_nor_dx_4k.exr", "rock_wall_08", "normal", "dx", "4k"),
        ("metal_plate_02_diff_1k.jpg", "metal_plate_02", "albedo", None, "1k"),
        ("metal_plate_metal_1k.jpg", "metal_plate", "metalness", None, "1k"),
        ("metal_plate_disp_2k.png", "metal_plate", "displacement", None, "2k"),
        ("x_col_1k.jpg", "x", "albedo", None, "1k"),
        ("leaf_translucent_1k.png", "leaf", "translucency", None, "1k"),
        ("Chainmail004_1K_Normal.jpg", "Chainmail004", "normal", None, "1k"),
        ("Chainmail004_1K_AmbientOcclusion.jpg", "Chainmail004", "ao", None, "1k"),
        ("Bricks076C_2K-PNG_NormalGL.png", "Bricks076C", "normal", "gl", "2k"),
        ("Bricks076C_2K-JPG_NormalDX.jpg", "Bricks076C", "normal", "dx", "2k"),
        ("Bricks076C_2K-JPG_Opacity.jpg", "Bricks076C", "opacity", None, "2k"),
        ("albedo.png", "", "albedo", None, None),
        ("T_Brick_BaseColor.tga", "T_Brick", "albedo", None, None),
        ("brick-roughness.png", "brick", "roughness", None, None),
        ("brick_Metallic.png", "brick", "metalness", None, None),
        ("brick_occlusion.png", "brick", "ao", None, None),
        ("brick_height.exr", "brick", "displacement", None, None),
        ("sample_tiles_rough_256px.png", "sample_tiles", "roughness", None, "256px"),
    ],
)
def test_recognised(name, slug, role, conv, res):
    m = parse_name(name)
    assert m is not None, name
    assert (m.slug, m.role, m.convention, m.res_label) == (slug, role, conv, res)


@pytest.mark.parametrize("name", ["metal_plate.png", "readme.txt", "preview.jpg", "x_diff_1k.mtlx", "Chainmail004.png"])
def test_not_recognised(name):
    assert parse_name(name) is None


def test_table_roles_are_known():
    assert {role for _, role, _ in MAP_TOKENS} <= set(ROLES)
    tokens = [tok for tok, _, _ in MAP_TOKENS]
    assert len(tokens) == len(set(tokens)), "a token must map to one role"


def test_dash_separated_generic_names_with_a_resolution():
    from texprep.ingest.naming import parse_name

    m = parse_name("brick-roughness-1k.png")
    assert (m.slug, m.role, m.res_label) == ("brick", "roughness", "1k")
    m = parse_name("Wood Floor-Albedo-2K.png")
    assert (m.role, m.res_label) == ("albedo", "2k")
    m = parse_name("normal-dx-2k.png")
    assert (m.role, m.convention) == ("normal", "dx")
    assert parse_name("4k.png") is None  # a resolution alone names no map
