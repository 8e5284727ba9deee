"""texprep's reader on meshopt / quantized / WebP files: glTF-Transform's output, its own, lying files.

tests/golden/web_torus_gltf_transform.glb is `gltf-transform optimize --compress meshopt
--texture-compress webp` (npm @gltf-transform/cli 4.5.1) of the torus that ``plain_torus`` builds
(docs/web.md, "Test fixture"): CI reads it without npm.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from python_deps import require_package
from web_assets import write_plain, write_web

from texprep.errors import InputError
from texprep.geometry.io import load_mesh
from texprep.gltf.read import read_primitives

mo = require_package("meshoptimizer")

FIXTURE = Path(__file__).parent / "golden" / "web_torus_gltf_transform.glb"


def split(path: Path) -> tuple[dict, bytes]:
    raw = path.read_bytes()
    n = struct.unpack_from("<I", raw, 12)[0]
    return json.loads(raw[20:20 + n]), raw[28 + n:]


def join(doc: dict, bin_chunk: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(bin_chunk), 0x004E4942) + bin_chunk
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


@pytest.fixture(scope="module")
def torus(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("torus")
    return tmp, load_mesh(write_plain(tmp))


def test_reads_gltf_transform_output(torus):
    _, ref = torus
    mesh = load_mesh(FIXTURE)
    assert mesh.n_faces == ref.n_faces
    extent = np.ptp(ref.positions, axis=0).max()
    assert np.allclose(mesh.positions.min(axis=0), ref.positions.min(axis=0), atol=1e-3 * extent)
    assert np.allclose(mesh.positions.max(axis=0), ref.positions.max(axis=0), atol=1e-3 * extent)
    # the same surface: each vertex of glTF-Transform's file lies on a vertex of ours (14-bit grid)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(ref.positions).query(mesh.positions)
    assert d.max() < 2e-4 * extent
    n = mesh.normals / np.linalg.norm(mesh.normals, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)


def test_gltf_transform_material_reads_with_webp_textures(tmp_path):
    from texprep.gltf.source_material import read_source_material

    found = read_source_material(FIXTURE, tmp_path, own_uvs=True)
    assert found is not None and found.pack is not None
    assert {"albedo", "normal"} <= set(found.pack.maps)
    assert all(m.path.suffix == ".webp" and m.width > 0 for m in found.pack.maps.values())


def test_own_streams_decode_with_meshoptimizers_api(tmp_path):
    """Each of our meshopt streams, decoded by the package's public decode_* functions, gives the
    bytes texprep's reader serves for that view."""
    from texprep.gltf.read import Buffers, read_document
    from texprep.web.decode import view_bytes

    path, _ = write_web(tmp_path, "web.glb", textures="keep")
    doc, bin_chunk = split(path)
    buffers = Buffers(*read_document(path), path)
    checked = set()
    for i, view in enumerate(doc["bufferViews"]):
        ext = view.get("extensions", {}).get("EXT_meshopt_compression")
        if ext is None:
            continue
        stream = bin_chunk[ext["byteOffset"]:ext["byteOffset"] + ext["byteLength"]]
        if ext["mode"] == "ATTRIBUTES":
            got = mo.decode_vertex_buffer(ext["count"], ext["byteStride"], stream, dtype=np.dtype((np.void, ext["byteStride"])))
            if ext.get("filter") == "OCTAHEDRAL":  # normals / tangents: the package's filter decoder
                got = mo.decode_filter_oct(np.frombuffer(got.tobytes(), np.uint8).copy(), ext["count"], ext["byteStride"])
            want = got.tobytes()
        else:
            # decoded as 32-bit (the package's wrapper always allocates uint32), then narrowed
            want = mo.decode_index_buffer(ext["count"], 4, stream).astype(
                "<u2" if ext["byteStride"] == 2 else "<u4").tobytes()
        assert bytes(view_bytes(doc, i, buffers, path)) == want
        checked.add(ext["mode"])
    assert checked == {"ATTRIBUTES", "TRIANGLES"}
    assert any(v.get("extensions", {}).get("EXT_meshopt_compression", {}).get("filter") == "OCTAHEDRAL"
               for v in doc["bufferViews"])


def test_fallback_and_required_forms_read_the_same(tmp_path):
    a, _ = write_web(tmp_path, "req.glb", textures="keep")
    b, _ = write_web(tmp_path, "fb.glb", textures="keep", fallback=True)
    pa, pb = read_primitives(a)[0], read_primitives(b)[0]
    assert np.array_equal(pa.positions, pb.positions) and np.array_equal(pa.faces, pb.faces)
    assert np.array_equal(pa.uvs, pb.uvs)


def _lie(path: Path, out: Path, change) -> Path:
    doc, bin_chunk = split(path)
    view = next(v for v in doc["bufferViews"] if "EXT_meshopt_compression" in v.get("extensions", {}))
    change(view, view["extensions"]["EXT_meshopt_compression"], doc)
    out.write_bytes(join(doc, bin_chunk))
    return out


LIES = {
    "huge count": (lambda v, e, d: (e.update(count=e["count"] * 10**6), v.update(byteLength=e["count"] * e["byteStride"])),
                   "cannot come from"),
    "length disagrees": (lambda v, e, d: v.update(byteLength=v["byteLength"] + 4), "is not the view's byteLength"),
    "stream past buffer": (lambda v, e, d: e.update(byteOffset=10**9), "runs past"),
    "bad mode": (lambda v, e, d: e.update(mode="STRIPS"), "mode"),
    "garbage stream": (lambda v, e, d: e.update(byteOffset=0), "does not decode"),
}


@pytest.mark.parametrize("lie", sorted(LIES))
def test_a_lying_file_is_one_input_error(tmp_path, lie):
    path, _ = write_web(tmp_path, "web.glb", textures="keep")
    change, words = LIES[lie]
    bad = _lie(path, tmp_path / "bad.glb", change)
    with pytest.raises(InputError, match=words):
        read_primitives(bad)


@pytest.mark.slow
def test_lying_file_on_the_command_line_is_one_line_exit_2(tmp_path):
    path, _ = write_web(tmp_path, "web.glb", textures="keep")
    bad = _lie(path, tmp_path / "bad.glb", LIES["huge count"][0])
    proc = subprocess.run([sys.executable, "-m", "texprep", "render", str(bad), "-o", str(tmp_path / "x.png")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "bad.glb" in proc.stderr and "cannot come from" in proc.stderr
    assert not (tmp_path / "x.png").exists()


def test_decoder_survives_mutated_streams(tmp_path):
    """meshoptimizer's decoders run in-process (not isolated, docs/web.md): they are specified
    safe on untrusted input. Seeded byte flips and truncations of real streams either decode to
    exactly the declared size or raise StreamError; the process never dies."""
    from texprep.web.meshopt import StreamError, decode

    path, _ = write_web(tmp_path, "web.glb", textures="keep")
    doc, bin_chunk = split(path)
    rng = np.random.default_rng(21)
    tried = failed = 0
    for view in doc["bufferViews"]:
        ext = view.get("extensions", {}).get("EXT_meshopt_compression")
        if ext is None:
            continue
        stream = bytearray(bin_chunk[ext["byteOffset"]:ext["byteOffset"] + ext["byteLength"]])
        for _ in range(60):
            bad = bytearray(stream)
            for at in rng.integers(0, len(bad), size=int(rng.integers(1, 8))):
                bad[at] = int(rng.integers(0, 256))
            if rng.random() < 0.3:
                bad = bad[: int(rng.integers(1, len(bad)))]
            tried += 1
            try:
                out = decode(bytes(bad), ext["mode"], ext["count"], ext["byteStride"], ext.get("filter", "NONE"))
                assert len(out) == ext["count"] * ext["byteStride"]
            except StreamError:
                failed += 1
    assert tried >= 180 and failed > 0
