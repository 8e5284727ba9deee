"""Write one output map per role into a folder; each writer returns its manifest entry."""

from __future__ import annotations

import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from texprep.color import srgb_encode
from texprep.errors import InputError
from texprep.ingest import imageio
from texprep.ingest.budget import arm_workers
from texprep.ingest.channels import (
    ARM_DEFAULTS,
    ARM_LAYOUT,
    RESAMPLE_FILTER,
    arm_channel,
    dx_to_gl,
    first_channel,
    normal_rgb,
    target_size,
    to_uint8,
    to_uint16,
)
from texprep.ingest.hashing import sha256_file
from texprep.ingest.naming import ROLES
from texprep.ingest.pack import Candidate, Plan

COPYABLE = {"jpeg": ".jpg", "png": ".png"}  # glTF embeds only PNG and JPEG


def copyable(info: imageio.ImageInfo, role: str) -> bool:
    """May this source be copied byte for byte? Only what glTF viewers read as it is.

    PNG, or a web JPEG (8-bit grey/YCbCr: a CMYK/YCCK JPEG decodes to different colours in
    every viewer); albedo must also be 8-bit RGB(A), an ARM or a normal map 8-bit RGB (a
    normal also OpenGL: write_normal checks) and a displacement a 16-bit grey PNG.
    """
    if not (info.format == "png" or info.web_jpeg):
        return False
    if role == "albedo":
        return info.bit_depth == 8 and info.channels in ((3, 4) if info.format == "png" else (3,))
    if role in ("arm", "normal"):
        return info.bit_depth == 8 and info.channels == 3
    if role == "displacement":
        return info.format == "png" and info.bit_depth == 16 and info.channels == 1
    return True


def _source_entry(c: Candidate) -> dict[str, Any]:
    i = c.info
    return {"file": c.file.name, "sha256": c.sha256, "width": i.width, "height": i.height,
            "channels": i.channels, "bit_depth": i.bit_depth, "format": i.format}


def _finish(path: Path, role: str, operation: str, sources: list[Candidate], *,
            info: imageio.ImageInfo | None = None, **extra: Any) -> dict[str, Any]:
    """Manifest entry for a written file, with its facts read back from the file itself (or
    ``info``, the header of a source whose very bytes it holds)."""
    info = info or imageio.probe(path, max_pixels=1 << 62)
    return {"file": path.name, "sha256": sha256_file(path), "width": info.width,
            "height": info.height, "channels": info.channels, "bit_depth": info.bit_depth,
            "colorspace": ROLES[role][0], "operation": operation,
            "sources": [_source_entry(c) for c in sources], **extra}


def _copy(c: Candidate, out: Path, stem: str, role: str, max_pixels: int, **extra: Any) -> dict[str, Any]:
    imageio.read(c.file.path, max_pixels)  # decode once so a corrupt file is refused, not copied
    target = out / f"{stem}{COPYABLE[c.info.format]}"
    shutil.copyfile(c.file.path, target)
    entry = _finish(target, role, "copied unchanged", [c], info=c.info, **extra)
    if entry["sha256"] != c.sha256:  # swapped or edited since it was hashed: never copy unseen bytes
        raise InputError("file changed while it was being ingested (sha256 differs); run again", c.file.label)
    return entry


def _native_ext(arr: np.ndarray) -> str:
    return ".exr" if arr.dtype.kind == "f" else ".png"


def write_albedo(c: Candidate, out: Path, stem: str, max_pixels: int) -> dict[str, Any]:
    # web RGB JPEG and 8-bit RGB(A) PNG pass through byte for byte; the rest becomes 8-bit sRGB PNG
    if copyable(c.info, "albedo"):
        return _copy(c, out, stem, "albedo", max_pixels)
    arr, info = imageio.read(c.file.path, max_pixels, channels=4)  # OIIO gives CMYK JPEGs as RGB
    if info.is_float:  # colour only: alpha is linear coverage, never sRGB-encoded
        n = 1 if arr.shape[2] in (1, 2) else 3
        arr = np.concatenate([srgb_encode(arr[..., :n]), np.clip(arr[..., n:], 0.0, 1.0)], axis=2)
    if arr.shape[2] < 3:  # grey (with or without alpha) -> RGB, alpha kept
        rgb = np.repeat(arr[..., :1], 3, axis=2)
        arr = np.concatenate([rgb, arr[..., 1:2]], axis=2) if arr.shape[2] == 2 else rgb
    target = imageio.write(out / f"{stem}.png", to_uint8(arr))
    why = f" (from {c.info.jpeg_frame[2]}-component JPEG)" if c.info.format == "jpeg" and c.info.jpeg_frame else ""
    return _finish(target, "albedo", f"converted to 8-bit sRGB PNG{why}", [c])


def write_normal(c: Candidate, out: Path, stem: str, plan: Plan, max_pixels: int) -> dict[str, Any]:
    facts = {"normal_convention": "gl", "source_convention": plan.normal_convention,
             "convention_decided_by": plan.convention_source}
    if plan.normal_convention == "gl" and copyable(c.info, "normal"):  # already what glTF reads: no re-encode
        return _copy(c, out, stem, "normal", max_pixels, **facts)
    arr, _ = imageio.read(c.file.path, max_pixels, channels=3)
    try:
        rgb = to_uint8(normal_rgb(arr))
    except ValueError as exc:
        raise InputError(str(exc), c.file.label) from None
    op = "8-bit PNG, alpha dropped" if c.info.channels > 3 else "8-bit PNG"
    if plan.normal_convention == "dx":
        rgb, op = dx_to_gl(rgb), op + ", green inverted (DirectX to OpenGL)"
    target = imageio.write(out / f"{stem}.png", rgb)
    return _finish(target, "normal", op, [c], **facts)


def write_arm(plan: Plan, out: Path, stem: str, max_pixels: int) -> dict[str, Any] | None:
    arm = plan.chosen.get("arm")
    layout = {"r": "ao", "g": "roughness", "b": "metalness"}
    if arm is not None:
        if copyable(arm.info, "arm"):
            return _copy(arm, out, stem, "arm", max_pixels, layout=layout, defaults={})
        if arm.info.channels < 3:
            raise InputError(f"an ARM map needs 3 channels, this one has {arm.info.channels}", arm.file.label)
        arr, _ = imageio.read(arm.file.path, max_pixels, channels=3)
        target = imageio.write(out / f"{stem}.png", to_uint8(arr))
        return _finish(target, "arm", "converted to 8-bit PNG", [arm], layout=layout, defaults={})
    parts = {r: plan.chosen.get(r) for r in ARM_LAYOUT}
    used = [c for c in parts.values() if c is not None]
    if not used:
        return None
    w, h = target_size([(c.info.height, c.info.width) for c in used])
    packed = np.empty((h, w, 3), dtype=np.uint8)

    def fill(i: int, role: str) -> None:  # decode channel 0 only, keep just its 8-bit result
        c = parts[role]
        if c is None:
            packed[..., i] = round(ARM_DEFAULTS[role] * 255)
        else:
            packed[..., i] = arm_channel(imageio.read(c.file.path, max_pixels, channels=1)[0], w, h)

    # OIIO decodes without the GIL: three at once when the memory budget allows (budget.py)
    with ThreadPoolExecutor(max_workers=arm_workers(plan)) as pool:
        list(pool.map(fill, range(3), ARM_LAYOUT))
    target = imageio.write(out / f"{stem}.png", packed)
    defaults = {r: ARM_DEFAULTS[r] for r, c in parts.items() if c is None}
    size = (packed.shape[1], packed.shape[0])  # the ARM's own size, not the largest map's
    resampled = [c.file.name for c in used if (c.info.width, c.info.height) != size]
    return _finish(target, "arm", "packed R=ao G=roughness B=metalness", used, layout=layout,
                   defaults=defaults, resampled=resampled, resample_filter=RESAMPLE_FILTER)


def write_displacement(c: Candidate, out: Path, stem: str, max_pixels: int) -> dict[str, Any]:
    if copyable(c.info, "displacement"):  # a 16-bit grey PNG is the output already
        return _copy(c, out, stem, "displacement", max_pixels)
    arr, info = imageio.read(c.file.path, max_pixels, channels=1)
    height = first_channel(arr)
    if info.is_float:  # keep 32-bit float heights as they are
        target = imageio.write(out / f"{stem}.exr", height.astype(np.float32))
        return _finish(target, "displacement", "channel 0 as 32-bit float EXR", [c])
    target = imageio.write(out / f"{stem}.png", to_uint16(height))
    return _finish(target, "displacement", f"channel 0 as 16-bit PNG (from {info.bit_depth}-bit)", [c])


def write_passthrough(role: str, c: Candidate, out: Path, stem: str, max_pixels: int) -> dict[str, Any]:
    """Data maps and extras keep their native bit depth: copied when PNG/JPEG, else re-encoded."""
    if copyable(c.info, role):
        return _copy(c, out, stem, role, max_pixels)
    arr, _ = imageio.read(c.file.path, max_pixels)
    target = imageio.write(out / f"{stem}{_native_ext(arr)}", arr)
    return _finish(target, role, f"re-encoded from {c.info.format} at native depth", [c])
