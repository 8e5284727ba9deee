"""The one pixel budget for every image texprep decodes, checked on the header before decoding.

OpenImageIO reads (texprep.ingest.imageio) and Pillow opens of embedded glTF images
(texprep.gltf.source_material) both call ``check_pixels``; a glTF image's size is read from its
own header bytes (PNG IHDR, JPEG SOF, WebP VP8/VP8L/VP8X) before Pillow sees it, since Pillow's
own limit (about 179 M pixels) raised ``DecompressionBombError`` as an internal error (issue 22,
B12) and differs from ingest's.
"""

from __future__ import annotations

import io
import struct
import warnings
from pathlib import Path
from typing import Any

from texprep.errors import InputError

MAX_PIXELS = 16384 * 16384  # larger headers are refused as likely decompression bombs


def check_pixels(width: int, height: int, path: str | Path, what: str = "image", max_pixels: int = MAX_PIXELS,
                 hint: str = "raise max_pixels if this is intended") -> None:
    """Refuse a ``width`` x ``height`` image over ``max_pixels``, in one line naming ``path`` and ``what``."""
    if width * height > max_pixels:
        raise InputError(f"{what} is {width}x{height} = {width * height} pixels, over the limit of {max_pixels}"
                         + (f" ({hint})" if hint else ""), path)


def dimensions(data: bytes) -> tuple[int, int] | None:
    """(width, height) from the header of encoded PNG, JPEG or WebP bytes; None for other formats."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR" and len(data) >= 24:
        return struct.unpack(">II", data[16:24])
    if data[:3] == b"\xff\xd8\xff":
        return _jpeg_size(data)
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP" and len(data) >= 30:
        kind = data[12:16]
        if kind == b"VP8X":
            return 1 + int.from_bytes(data[24:27], "little"), 1 + int.from_bytes(data[27:30], "little")
        if kind == b"VP8L":
            bits = int.from_bytes(data[21:25], "little")
            return 1 + (bits & 0x3FFF), 1 + ((bits >> 14) & 0x3FFF)
        if kind == b"VP8 ":
            return int.from_bytes(data[26:28], "little") & 0x3FFF, int.from_bytes(data[28:30], "little") & 0x3FFF
    return None


def jpeg_sof(raw: bytes) -> int | None:
    """Where a JPEG's frame header (SOF marker, with its components byte) starts; None if absent."""
    pos = 2
    while pos + 4 <= len(raw) and raw[pos] == 0xFF:
        marker = raw[pos + 1]
        if marker == 0xFF:  # fill byte before a marker
            pos += 1
            continue
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC) and pos + 10 <= len(raw):
            return pos
        if marker == 0xDA:  # start of scan before any frame header
            return None
        pos += 2 + int.from_bytes(raw[pos + 2 : pos + 4], "big")
    return None


def _jpeg_size(raw: bytes) -> tuple[int, int] | None:
    pos = jpeg_sof(raw)
    if pos is None:
        return None
    height, width = struct.unpack(">HH", raw[pos + 5 : pos + 9])
    return width, height


def open_encoded(data: bytes, path: str | Path, what: str, max_pixels: int = MAX_PIXELS) -> Any:
    """A lazily decoded Pillow image of encoded ``data`` (``what`` inside the file ``path``), its
    size checked against the budget first; use it in a ``with`` block."""
    from PIL import Image, UnidentifiedImageError

    size = dimensions(data)
    if size is not None:
        check_pixels(*size, path, what, max_pixels, hint="")
    if Image.MAX_IMAGE_PIXELS is not None and Image.MAX_IMAGE_PIXELS < max_pixels:
        Image.MAX_IMAGE_PIXELS = max_pixels  # Pillow's own limit no lower than the budget it backs up
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # the budget above decides
            img = Image.open(io.BytesIO(data))
    except Image.DecompressionBombError:  # a format whose header is not read above
        raise InputError(f"{what} is larger than Pillow's decompression-bomb limit", path) from None
    except (UnidentifiedImageError, OSError) as exc:
        raise InputError(f"{what} is not an image Pillow can read ({exc})", path) from None
    check_pixels(img.width, img.height, path, what, max_pixels, hint="")
    return img
