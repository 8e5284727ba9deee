"""Face-index bounds at the exact boundary, for the cases tests/test_safety_meshes.py leaves open.

Every 0-based reader: index N-1 of N vertices loads and names that vertex; index N is one line
naming the file, exit 2 (never "internal", exit 1). Covered here: PLY binary (both byte orders),
PLY through the CLI (where the off-by-one once exited 1), glTF with uint8 / uint16 / uint32
indices in a .gltf with an external .bin, a second primitive whose bound is its own vertex count
(not the merged one), OBJ and OFF through the CLI. STL has no indices: nothing to bound.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from texprep.cli import app
from texprep.errors import InputError
from texprep.geometry.io import load_mesh

TRI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])  # N = 4


def _cli_refuses(model: Path, tmp_path: Path, *fragments: str, method: str = "box") -> None:
    """`texprep unwrap MODEL` is one stderr line naming MODEL, exit 2, and writes nothing."""
    out = tmp_path / "out.glb"
    res = CliRunner().invoke(app, ["unwrap", str(model), "--method", method, "--no-tangents", "-o", str(out)])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(model) in lines[0] and "internal" not in lines[0], res.stderr
    for f in fragments:
        assert f in lines[0], lines[0]
    assert not out.exists()


def _loads_corner(model: Path, corner: int) -> None:
    """The file loads as one triangle whose last corner is vertex ``corner`` of TRI."""
    mesh = load_mesh(model)
    assert mesh.n_faces == 1
    np.testing.assert_allclose(mesh.positions[mesh.indices[0]], TRI[[0, 1, corner]])


# --- PLY binary: the header says the byte order, the body is packed structs

def _ply_binary(path: Path, last: int, order: str) -> Path:
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[order]
    head = (
        f"ply\nformat {fmt} 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    body = b"".join(struct.pack(f"{order}3f", *v) for v in TRI)
    body += struct.pack(f"{order}B3i", 3, 0, 1, last)
    path.write_bytes(head + body)
    return path


@pytest.mark.parametrize("order", ["<", ">"])
def test_ply_binary_last_index_loads_and_n_is_refused(tmp_path, order):
    _loads_corner(_ply_binary(tmp_path / "ok.ply", 3, order), 3)
    with pytest.raises(InputError) as err:
        load_mesh(_ply_binary(tmp_path / "bad.ply", 4, order))
    assert str(err.value).startswith(f"{tmp_path / 'bad.ply'}: ") and err.value.exit_code == 2
    assert "(the mesh has 4 vertices)" in str(err.value)


@pytest.mark.parametrize("last", [4, 5, -1])
def test_ply_ascii_out_of_range_through_the_cli_is_exit_2(tmp_path, last):
    p = tmp_path / "m.ply"
    p.write_text(
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        + "".join(f"{x:g} {y:g} {z:g}\n" for x, y, z in TRI) + f"3 0 1 {last}\n"
    )
    _cli_refuses(p, tmp_path, "do not exist", "4 vertices")


def test_ply_binary_n_through_the_cli_is_exit_2(tmp_path):
    _cli_refuses(_ply_binary(tmp_path / "m.ply", 4, "<"), tmp_path, "4 vertices")


# --- glTF: a .gltf with an external .bin; indices of every allowed component type

COMPONENT = {5121: "<u1", 5123: "<u2", 5125: "<u4"}


def _pad4(b: bytes) -> bytes:
    return b + b"\0" * (-len(b) % 4)


def _gltf(path: Path, prims: list[tuple[np.ndarray, list[int]]], component: int = 5125,
          embed: bool = False) -> Path:
    """A .gltf whose mesh has one primitive per (positions, indices) pair."""
    blob, views, accessors, primitives = b"", [], [], []
    for pos, idx in prims:
        for arr, target in ((np.asarray(pos, "<f4"), "pos"), (np.asarray(idx, COMPONENT[component]), "idx")):
            views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": arr.nbytes})
            blob = _pad4(blob + arr.tobytes())
            acc = {"bufferView": len(views) - 1, "count": len(arr)}
            if target == "pos":
                acc |= {"componentType": 5126, "type": "VEC3", "min": arr.min(0).tolist(), "max": arr.max(0).tolist()}
            else:
                acc |= {"componentType": component, "type": "SCALAR"}
            accessors.append(acc)
        primitives.append({"attributes": {"POSITION": len(accessors) - 2}, "indices": len(accessors) - 1})
    if embed:
        uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    else:
        uri = path.with_suffix(".bin").name
        path.with_suffix(".bin").write_bytes(blob)
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": primitives}],
        "buffers": [{"byteLength": len(blob), "uri": uri}],
        "bufferViews": views, "accessors": accessors,
    }
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("component", sorted(COMPONENT))
def test_gltf_index_boundary_for_every_index_type(tmp_path, component):
    _loads_corner(_gltf(tmp_path / "ok.gltf", [(TRI, [0, 1, 3])], component), 3)
    bad = _gltf(tmp_path / "bad.gltf", [(TRI, [0, 1, 4])], component)
    with pytest.raises(InputError) as err:
        load_mesh(bad)
    assert str(err.value).startswith(f"{bad}: ") and "index 4 is past the last vertex (it has 4)" in str(err.value)


def test_gltf_second_primitive_is_bounded_by_its_own_vertices(tmp_path):
    # merged, the two primitives have 7 vertices: index 3 of a 3-vertex primitive must still fail
    ok = _gltf(tmp_path / "ok.gltf", [(TRI, [0, 1, 3]), (TRI[:3] + 5, [0, 1, 2])], embed=True)
    mesh = load_mesh(ok)
    assert mesh.n_vertices == 7 and mesh.n_faces == 2
    np.testing.assert_allclose(mesh.positions[mesh.indices[1]], TRI[:3] + 5)
    bad = _gltf(tmp_path / "bad.gltf", [(TRI, [0, 1, 3]), (TRI[:3] + 5, [0, 1, 3])], embed=True)
    with pytest.raises(InputError, match=r"index 3 is past the last vertex \(it has 3\)"):
        load_mesh(bad)
    _cli_refuses(bad, tmp_path, "index 3 is past the last vertex")


# --- OBJ (1-based, negative = relative) and OFF through the CLI

QUAD = "".join(f"v {x:g} {y:g} {z:g}\n" for x, y, z in TRI)


@pytest.mark.parametrize(("face", "corner"), [("f 1 2 4", 3), ("f -4 -3 -1", 3), ("f 1 2 -2", 2)])
def test_obj_boundary_indices_load(tmp_path, face, corner):
    p = tmp_path / "m.obj"
    p.write_text(QUAD + face + "\n")
    _loads_corner(p, corner)


@pytest.mark.parametrize(
    ("face", "fragment"),
    [("f 1 2 5", "v index 5 is past the last one (the file has 4)"),
     ("f -5 2 3", "relative v index -5 reaches before the first one"),
     ("f 0 2 3", "v index 0 is invalid")],
)
def test_obj_out_of_range_through_the_cli_is_exit_2(tmp_path, face, fragment):
    p = tmp_path / "m.obj"
    p.write_text(QUAD + face + "\n")
    _cli_refuses(p, tmp_path, "line 5", fragment)


def test_obj_relative_index_counts_from_its_own_line(tmp_path):
    # -1 after three v lines is vertex 3, even though a fourth v line follows the face
    p = tmp_path / "m.obj"
    p.write_text("".join(QUAD.splitlines(keepends=True)[:3]) + "f 1 2 -1\n" + QUAD.splitlines(keepends=True)[3])
    mesh = load_mesh(p)
    np.testing.assert_allclose(mesh.positions[mesh.indices[0]], TRI[[0, 1, 2]])
    p.write_text("".join(QUAD.splitlines(keepends=True)[:3]) + "f 1 2 -4\n" + QUAD.splitlines(keepends=True)[3])
    _cli_refuses(p, tmp_path, "relative v index -4", "3 defined above this line")


def test_off_n_through_the_cli_is_exit_2(tmp_path):
    p = tmp_path / "m.off"
    p.write_text("OFF\n4 1 0\n" + "".join(f"{x:g} {y:g} {z:g}\n" for x, y, z in TRI) + "3 0 1 4\n")
    _cli_refuses(p, tmp_path, "vertex index 4", "the file has 4")
    p.write_text("OFF\n4 1 0\n" + "".join(f"{x:g} {y:g} {z:g}\n" for x, y, z in TRI) + "3 0 1 3\n")
    _loads_corner(p, 3)


# --- xatlas's edge-case models: which must unwrap and which must be refused (no "0 or 2")

EDGE_OK = ["degenerate_edge.obj", "double_sided.obj", "duplicate_edge.obj", "zero_length_edge.obj"]


@pytest.mark.parametrize("method", ["spherical", "cylindrical", "box", "xatlas"])
def test_edge_case_models_unwrap_or_are_refused_as_decided(data_dir, tmp_path, method):
    # a model with at least one face of non-zero area unwraps (degenerate faces ride along);
    # a model whose every face has zero area is bad input: nothing to unwrap, exit 2
    folder = data_dir / "models" / "xatlas-edge-cases"
    runner = CliRunner()
    for name in EDGE_OK:
        out = tmp_path / f"{name}.glb"
        res = runner.invoke(app, ["unwrap", str(folder / name), "-m", method, "-o", str(out), "--json"])
        assert res.exit_code == 0, (name, res.output)
        assert json.loads(res.stdout)["triangles"] >= 1 and out.read_bytes()[:4] == b"glTF"
    _cli_refuses(folder / "zero_area_face.obj", tmp_path, "all 1 faces are degenerate (zero area): nothing to unwrap",
                 method=method)
