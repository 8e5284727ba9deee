"""Web textures: every image re-encoded as WebP / AVIF / PNG through Pillow, resized when asked.

- Colour space from the slots that read the image: baseColor / emissive are sRGB and are
  resized in linear light (decode sRGB -> linear float, Lanczos per channel, encode again);
  normal maps are resized as vectors (2c - 1, filtered, renormalised); other data maps as they are.
- Sizes: the longest side at most ``max_texture``; a resized map gets power-of-two sides (the
  nearest power of two at or under the limit), which every mip chain and GPU likes.
- Normal maps are lossless unless ``normal_quality`` is given; other maps use ``quality``.
- A re-encoded image that is larger than the embedded one, with the same pixels size, keeps the
  original bytes (never bigger, never further from the source).
- Images are encoded on a small thread pool (Pillow's codecs release the GIL).
"""

from __future__ import annotations

import io
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from texprep.color import srgb_decode, srgb_encode
from texprep.errors import InputError
from texprep.gltf.model import GltfModel
from texprep.web.decode import IMAGE_EXTENSIONS, texture_source

MAX_PIXELS = 1 << 28  # 16k x 16k: checked from the header before a pixel is decoded
EXTENSION = {"webp": "EXT_texture_webp", "avif": "EXT_texture_avif"}
MIME = {"webp": "image/webp", "avif": "image/avif", "png": "image/png"}
SRGB_SLOTS = ("baseColorTexture", "emissiveTexture")


@dataclass(frozen=True)
class TextureStats:
    image: int
    role: str  # srgb | normal | linear
    before: tuple[int, int]
    after: tuple[int, int]
    bytes_before: int
    bytes_after: int
    mime: str


def image_size(data: bytes) -> tuple[int, int] | None:
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as img:
            return img.size
    except Exception:  # Pillow raises many types for data it cannot read
        return None


def roles(model: GltfModel) -> dict[int, str]:
    """image index -> srgb | normal | linear, from the material slots that sample it."""
    out: dict[int, str] = {}
    textures = model.doc.get("textures", [])
    for mat in model.doc.get("materials", []):
        pbr = mat.get("pbrMetallicRoughness", {})
        slots = {**{k: v for k, v in pbr.items() if k.endswith("Texture")},
                 **{k: v for k, v in mat.items() if k.endswith("Texture")}}
        for slot, info in slots.items():
            tex = info.get("index") if isinstance(info, dict) else None
            if not isinstance(tex, int) or not 0 <= tex < len(textures):
                continue
            image = texture_source(textures[tex])
            role = "srgb" if slot in SRGB_SLOTS else "normal" if slot == "normalTexture" else "linear"
            if isinstance(image, int) and out.get(image) != "srgb":  # sRGB wins if an image has both uses
                out[image] = role
    return out


def target_size(size: tuple[int, int], max_texture: int | None) -> tuple[int, int]:
    """``size`` if it fits ``max_texture``, else power-of-two sides with the longest at most the limit."""
    w, h = size
    if max_texture is None or max(w, h) <= max_texture:
        return size
    s = max_texture / max(w, h)

    def pot(x: float) -> int:
        p = 1 << max(0, int(round(np.log2(max(x, 1.0)))))
        return min(p, 1 << int(np.floor(np.log2(max_texture))))

    return pot(w * s), pot(h * s)


def _resize(px: np.ndarray, size: tuple[int, int], role: str) -> np.ndarray:
    """(H, W, C) float in 0..1 resized to ``size`` (w, h) with Lanczos, per role."""
    from PIL import Image

    if role == "srgb":
        px = np.concatenate([srgb_decode(px[..., :3]), px[..., 3:]], axis=2)
    elif role == "normal":
        px = px * 2.0 - 1.0
    chans = [np.asarray(Image.fromarray(np.ascontiguousarray(px[..., c], np.float32), "F")
                        .resize(size, Image.Resampling.LANCZOS)) for c in range(px.shape[2])]
    out = np.stack(chans, axis=2).astype(np.float64)
    if role == "srgb":
        out[..., :3] = srgb_encode(out[..., :3])
    elif role == "normal":
        xyz = out[..., :3]
        xyz /= np.maximum(np.linalg.norm(xyz, axis=2, keepdims=True), 1e-12)
        out = out * 0.5 + 0.5
    return np.clip(out, 0.0, 1.0)


def encode_image(data: bytes, role: str, fmt: str, quality: int, normal_quality: int | None,
                 max_texture: int | None) -> tuple[bytes, str, tuple[int, int], tuple[int, int]]:
    """(bytes, mime, size before, size after) of one embedded image re-encoded as ``fmt``."""
    from PIL import Image

    try:
        img = Image.open(io.BytesIO(data))
        if img.width * img.height > MAX_PIXELS:
            raise InputError(f"an image is {img.width} x {img.height} pixels (limit {MAX_PIXELS:,})")
        img.load()
    except InputError:
        raise
    except Exception as exc:  # Pillow raises many types for undecodable data
        raise InputError(f"an embedded image cannot be decoded ({exc})") from None
    before = img.size
    alpha = "A" in img.getbands() and img.getchannel("A").getextrema()[0] < 255
    if img.mode.startswith("I;16") or img.mode in ("I", "F"):
        arr = np.asarray(img, np.float64) / (65535.0 if img.mode.startswith("I;16") else 1.0)
        img = Image.fromarray(np.clip(arr * 255 + 0.5, 0, 255).astype(np.uint8), "L")
    img = img.convert("RGBA" if alpha else ("L" if img.mode in ("L", "1") and role != "normal" else "RGB"))
    after = target_size(before, max_texture)
    if after != before:
        px = np.asarray(img, np.float64) / 255.0
        px = px[..., None] if px.ndim == 2 else px
        out = (_resize(px, after, role) * 255 + 0.5).astype(np.uint8)
        img = Image.fromarray(out[..., 0] if out.shape[2] == 1 else out)
    if fmt == "avif" and img.mode == "L":
        img = img.convert("RGB")
    buf = io.BytesIO()
    lossless = role == "normal" and normal_quality is None
    q = normal_quality if role == "normal" and normal_quality is not None else quality
    if fmt == "webp":
        # method 5: 2.3 % smaller than libwebp's default 4 on a 2K albedo, in the same time (6: -4.6 %, 2.5x)
        img.save(buf, "WEBP", lossless=lossless, quality=100 if lossless else q, method=5, exact=lossless)
    elif fmt == "avif":
        img.save(buf, "AVIF", quality=100 if lossless else q, speed=8,
                 subsampling="4:4:4" if role != "srgb" else "4:2:0")
    else:
        img.save(buf, "PNG")
    return buf.getvalue(), MIME[fmt], before, after


def optimize_textures(model: GltfModel, fmt: str, quality: int, normal_quality: int | None,
                      max_texture: int | None, workers: int = 2) -> list[TextureStats]:
    """Re-encode every embedded image of ``model`` (in place); textures point at them via the extension."""
    from texprep.web.deps import pillow_codec

    if fmt == "keep" or not model.doc.get("images"):
        return []
    if fmt in ("webp", "avif"):
        pillow_codec(fmt)
    role_of = roles(model)
    images = model.doc["images"]
    jobs = [(i, im) for i, im in enumerate(images) if "bufferView" in im]
    with ThreadPoolExecutor(max(1, workers)) as pool:
        done = list(pool.map(lambda j: encode_image(bytes(model.blobs[j[1]["bufferView"]].as_buffer()),
                                                    role_of.get(j[0], "linear"), fmt, quality, normal_quality,
                                                    max_texture), jobs))
    stats, converted = [], set()
    for (i, image), (data, mime, before, after) in zip(jobs, done, strict=True):
        old = model.blobs[image["bufferView"]]
        if after == before and len(data) >= old.nbytes and image.get("mimeType") in (*MIME.values(), "image/jpeg"):
            data, mime = bytes(old.as_buffer()), image["mimeType"]  # never bigger at the same size
        else:
            model.blobs[image["bufferView"]] = type(old)(data)
        image["mimeType"] = mime
        if mime in ("image/webp", "image/avif"):
            converted.add(i)
        stats.append(TextureStats(i, role_of.get(i, "linear"), before, after, old.nbytes, len(data), mime))
    _point_textures(model, converted)
    return stats


def _point_textures(model: GltfModel, ext_images: set[int]) -> None:
    """Textures sampling a WebP / AVIF image use its extension (required: no PNG/JPEG fallback)."""
    used: set[str] = set()
    mimes = {i: im.get("mimeType") for i, im in enumerate(model.doc.get("images", []))}
    for tex in model.doc.get("textures", []):
        src = texture_source(tex)
        exts = tex.setdefault("extensions", {})
        for name in IMAGE_EXTENSIONS:
            exts.pop(name, None)
        tex.pop("source", None)
        if src in ext_images:
            name = EXTENSION["webp" if mimes[src] == "image/webp" else "avif"]
            exts[name] = {"source": src}
            used.add(name)
        elif src is not None:
            tex["source"] = src
        if not exts:
            tex.pop("extensions")
    for key in ("extensionsUsed", "extensionsRequired"):
        kept = [e for e in model.doc.get(key, []) if e not in IMAGE_EXTENSIONS] + sorted(used)
        if kept:
            model.doc[key] = kept
        else:
            model.doc.pop(key, None)
