"""Per-primitive materials: a glTF whose primitives use several materials renders each with its own.

CesiumMilkTruck has four materials (truck: a base-colour texture; glass, window_trim: factors;
wheels: a texture) on primitives of which only some have UVs. Its logo (saturated blue and green
in the truck texture) must appear on screen; drawn with the glTF default material it cannot.
"""

from __future__ import annotations

import numpy as np
import pytest

from texprep.gltf.read import read_primitives
from texprep.render.camera import Camera
from texprep.render.env import sky_environment
from texprep.render.job import load_asset
from texprep.render.materials import primitive_materials
from texprep.render.scene import RenderOptions, render


@pytest.fixture(scope="module")
def truck(data_dir):
    return data_dir / "gltf-reference" / "CesiumMilkTruck.glb"


def _saturated(image: np.ndarray) -> float:
    """Share of pixels whose channels spread over more than 80 of 255 (the logo's blue and green)."""
    px = image.reshape(-1, 3).astype(int)
    return float(((px.max(1) - px.min(1)) > 80).mean())


def test_primitives_carry_their_material_index(truck):
    prims = read_primitives(truck)
    assert sorted({p.material for p in prims}) == [0, 1, 2, 3]


def test_parts_cover_the_loaded_mesh(truck, tmp_path):
    parts, uvs = primitive_materials(truck, tmp_path)
    asset = load_asset(truck, tmp_path)
    assert sum(p.n_faces for p in parts) == asset.mesh.n_faces
    assert [p.first_face for p in parts] == list(np.cumsum([0] + [p.n_faces for p in parts[:-1]]))
    assert len(uvs) == asset.mesh.n_vertices and asset.mesh.uvs is not None
    textured = {p.material.name for p in parts if p.material is not None and p.material.get("albedo") is not None}
    assert textured == {"truck", "wheels"}
    assert asset.parts == tuple(parts)


def test_one_material_file_has_no_parts(data_dir, tmp_path):
    assert primitive_materials(data_dir / "gltf-reference" / "DamagedHelmet.glb", tmp_path) is None


def test_each_primitive_is_drawn_with_its_material(truck, tmp_path):
    asset = load_asset(truck, tmp_path)
    opts = RenderOptions(size=192, camera=Camera.view("three-quarter"), background=False)
    env = sky_environment(256)
    own = render(asset, env, opts).image
    plain = render(asset.replace(material=None, parts=()), env, opts).image
    assert _saturated(own) > 0.01  # the logo covers a good part of the truck's side
    assert _saturated(plain) < _saturated(own) / 4


def test_a_normal_map_without_tangent_gets_mikktspace_tangents(data_dir, tmp_path):
    # Poly Haven's crowbar has a normal map and no TANGENT: glTF says clients compute them
    crowbar = data_dir / "models" / "polyhaven" / "crowbar_01" / "crowbar_01_1k.gltf"
    asset = load_asset(crowbar, tmp_path)
    assert asset.mesh.tangents is None and asset.material.get("normal") is not None
    opts = RenderOptions(mode="normals", size=256, camera=Camera.view("front"), background=False)
    mapped = render(asset, None, opts).image.astype(int)
    smooth = render(asset.replace(material=None), None, opts).image.astype(int)
    covered = smooth.sum(axis=2) > 0
    assert covered.mean() > 0.02
    # the map's (subtle) detail bends the normals on a good part of the thin bar, not everywhere;
    # without tangents the map is not applied and the two pictures are identical
    moved = np.abs(mapped - smooth).max(axis=2)[covered] > 2
    assert 0.15 < moved.mean() < 0.9
