"""texprep.images: one pixel budget for every image texprep decodes, read from the header before
anything is decoded (OpenImageIO files and the images embedded in a glTF alike)."""

from __future__ import annotations

import io
import json
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest
from PIL import Image

from texprep import images
from texprep.errors import InputError
from texprep.gltf.source_material import read_source_material
from texprep.ingest import imageio


def png_header(width: int, height: int) -> bytes:
    """A PNG whose header claims ``width`` x ``height`` (its data is a few bytes: never decodable)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def glb_with_image(src: Path, dst: Path, image: bytes) -> Path:
    """``src`` (a textured .glb) with its first image replaced by ``image``, embedded in the BIN chunk."""
    raw = src.read_bytes()
    json_len = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20:20 + json_len])
    blob = bytearray(raw[20 + json_len + 8:])
    blob += b"\0" * (-len(blob) % 4)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(image)})
    blob += image + b"\0" * (-len(image) % 4)
    doc["images"][0] = {"bufferView": len(doc["bufferViews"]) - 1, "mimeType": "image/png", "name": "huge"}
    doc["buffers"][0]["byteLength"] = len(blob)
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    total = 12 + 8 + len(js) + 8 + len(blob)
    dst.write_bytes(b"glTF" + struct.pack("<II", 2, total) + struct.pack("<I", len(js)) + b"JSON" + js
                    + struct.pack("<I", len(blob)) + b"BIN\0" + bytes(blob))
    return dst


@pytest.mark.parametrize("fmt", ["PNG", "JPEG", "WEBP"])
def test_header_sizes_match_what_pillow_decodes(fmt):
    for size in ((1, 1), (37, 5), (640, 480)):
        buf = io.BytesIO()
        Image.new("RGB", size, (10, 200, 30)).save(buf, format=fmt, **({"lossless": True} if fmt == "WEBP" else {}))
        assert images.dimensions(buf.getvalue()) == size
    buf = io.BytesIO()
    Image.new("RGB", (300, 7)).save(buf, format="WEBP", quality=50)  # lossy VP8
    assert images.dimensions(buf.getvalue()) == (300, 7)


def test_an_embedded_image_over_the_budget_is_one_line_naming_the_glb_and_the_image(data_dir, tmp_path):
    # issue 22 B12: Pillow's own limit raised DecompressionBombError as an internal error
    glb = glb_with_image(data_dir / "gltf-reference" / "BoxTextured.glb", tmp_path / "bomb.glb", png_header(40000, 40000))
    with pytest.raises(InputError) as info:
        read_source_material(glb, tmp_path / "work", own_uvs=True)
    msg = str(info.value)
    assert msg.startswith(str(glb)) and "embedded image 0" in msg and "40000x40000" in msg and "\n" not in msg
    assert not (tmp_path / "work" / "source-material" / "albedo").exists() or not any((tmp_path / "work").rglob("*.png"))


def test_an_embedded_image_within_the_budget_is_not_refused_by_pillows_lower_limit(data_dir, tmp_path):
    side = int(images.MAX_PIXELS ** 0.5)  # 16384: Pillow alone refuses it (about 179 M pixels)
    with images.open_encoded(png_header(side, side), tmp_path / "m.glb", "material image") as img:
        assert img.size == (side, side)  # the header only: nothing was decoded
    with pytest.raises(InputError, match=f"{side}x{side + 1} = "):
        images.open_encoded(png_header(side, side + 1), tmp_path / "m.glb", "material image")


def test_files_read_through_openimageio_share_the_budget(tmp_path):
    path = tmp_path / "m.png"
    Image.new("RGB", (20, 20)).save(path)
    assert imageio.DEFAULT_MAX_PIXELS == images.MAX_PIXELS
    with pytest.raises(InputError, match="image is 20x20 = 400 pixels, over the limit of 399"):
        imageio.read(path, max_pixels=399)
    assert imageio.read(path, max_pixels=400)[0].shape == (20, 20, 3)


@pytest.mark.slow
@pytest.mark.parametrize("command", [["render", "--size", "16"], ["unwrap", "--method", "as-is"]])
def test_commands_refuse_an_image_bomb_in_one_line(data_dir, tmp_path, command):
    glb = glb_with_image(data_dir / "gltf-reference" / "BoxTextured.glb", tmp_path / "bomb.glb", png_header(40000, 40000))
    out = tmp_path / "out" / ("x.png" if command[0] == "render" else "x.glb")
    res = subprocess.run([sys.executable, "-m", "texprep", command[0], str(glb), *command[1:], "-o", str(out)],
                         capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "bomb.glb" in res.stderr and "embedded image" in res.stderr
    assert "internal" not in res.stderr and not (tmp_path / "out").exists()
