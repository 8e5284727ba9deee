"""What texprep's glTF reader needs from the web extensions (called from texprep/gltf/read.py).

- ``view_bytes``: a bufferView's bytes, decoded when it carries EXT_meshopt_compression (both
  the required form, whose fallback buffer holds no data, and the fallback form); sizes are
  checked against the extension's rules and the stream's length before anything is allocated.
- ``texture_source``: the image a texture samples, through EXT_texture_webp / EXT_texture_avif
  when it has no core ``source``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from texprep.errors import InputError

MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")
IMAGE_EXTENSIONS = ("EXT_texture_webp", "EXT_texture_avif")


def meshopt_of(view: dict[str, Any]) -> tuple[str, dict[str, Any]] | None:
    """(extension name, its object) when the view is meshopt-compressed, else None."""
    exts = view.get("extensions")
    if not isinstance(exts, dict):
        return None
    for name in MESHOPT:
        if isinstance(exts.get(name), dict):
            return name, exts[name]
    return None


def view_bytes(doc: dict[str, Any], index: int, buffers, path: Path) -> memoryview:
    """The decoded bytes of meshopt-compressed bufferView ``index`` (``buffers``: read.Buffers)."""
    from texprep.web.meshopt import StreamError, decode

    cache = buffers.__dict__.setdefault("meshopt_views", {})
    if index in cache:
        return cache[index]
    view = doc["bufferViews"][index]
    name, ext = meshopt_of(view)
    what = f"bufferView {index} ({name})"
    fields = {}
    for key in ("buffer", "byteLength", "byteStride", "count"):
        value = ext.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise InputError(f"{what}: {key} must be a non-negative integer, got {value!r}", path)
        fields[key] = value
    offset = ext.get("byteOffset", 0)
    if not isinstance(offset, int) or isinstance(offset, bool) or offset < 0:
        raise InputError(f"{what}: byteOffset must be a non-negative integer, got {offset!r}", path)
    mode, filt = ext.get("mode"), ext.get("filter", "NONE")
    if fields["count"] * fields["byteStride"] != view.get("byteLength"):
        raise InputError(f"{what}: count {fields['count']:,} x byteStride {fields['byteStride']} is not the "
                         f"view's byteLength {view.get('byteLength')!r}", path)
    buf = buffers[fields["buffer"]]
    if offset + fields["byteLength"] > len(buf):
        raise InputError(f"{what}: its stream (bytes {offset:,}..{offset + fields['byteLength']:,}) runs past "
                         f"buffer {fields['buffer']} ({len(buf):,} bytes)", path)
    try:
        data = decode(buf[offset:offset + fields["byteLength"]], mode, fields["count"], fields["byteStride"], filt)
    except StreamError as exc:
        raise InputError(f"{what}: {exc}", path) from None
    cache[index] = memoryview(data)
    return cache[index]


def texture_source(texture: dict[str, Any]) -> Any:
    """The image index a texture samples: core ``source``, else its WebP / AVIF extension's."""
    if "source" in texture:
        return texture["source"]
    exts = texture.get("extensions")
    for name in IMAGE_EXTENSIONS:
        ext = exts.get(name) if isinstance(exts, dict) else None
        if isinstance(ext, dict) and "source" in ext:
            return ext["source"]
    return None


AVIF_BRANDS = (b"ftypavif", b"ftypavis")
MAX_IMAGE_PIXELS = 1 << 28  # as texprep/web/textures.py: checked from the header first


def readable_image(data: bytes, where: str, path: Path) -> bytes:
    """``data`` as it is, or an AVIF image as PNG bytes (OpenImageIO, the renderer's reader, has no AVIF)."""
    if data[4:12] not in AVIF_BRANDS:
        return data
    import io

    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as img:
            if img.width * img.height > MAX_IMAGE_PIXELS:
                raise InputError(f"AVIF image {where} is {img.width} x {img.height} pixels "
                                 f"(limit {MAX_IMAGE_PIXELS:,})", path)
            img.load()
            out = io.BytesIO()
            img.save(out, "PNG")
    except InputError:
        raise
    except Exception as exc:  # Pillow raises many types for undecodable data
        raise InputError(f"AVIF image {where} cannot be decoded ({exc})", path) from None
    return out.getvalue()
