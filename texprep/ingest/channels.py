"""Channel work on decoded pixels: ARM pack/split, DirectX->OpenGL normals, bit-depth moves."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import OpenImageIO as oiio

RESAMPLE_FILTER = "triangle"  # bilinear tent (widened when shrinking): never overshoots data
ARM_LAYOUT = ("ao", "roughness", "metalness")  # R, G, B (glTF occlusion + metallicRoughness)
ARM_DEFAULTS = {"ao": 1.0, "roughness": 1.0, "metalness": 0.0}  # glTF defaults when missing


# round(v*255/65535) for every 16-bit v: a lookup holds no uint32 temporaries
_U16_TO_U8 = ((np.arange(65536, dtype=np.uint32) * 255 + 32767) // 65535).astype(np.uint8)


def to_uint8(arr: np.ndarray) -> np.ndarray:
    """Round any native type to 8 bits: uint16 by v*255/65535, float clipped to [0, 1]."""
    if arr.dtype == np.uint8:
        return arr
    if arr.dtype == np.uint16:
        return _U16_TO_U8[arr]
    return np.round(np.clip(arr, 0.0, 1.0) * 255.0).astype(np.uint8)


def to_uint16(arr: np.ndarray) -> np.ndarray:
    """Widen 8-bit (v*257, exact) or round float to 16 bits; uint16 is returned unchanged."""
    if arr.dtype == np.uint16:
        return arr
    if arr.dtype == np.uint8:
        return arr.astype(np.uint16) * 257
    return np.round(np.clip(arr, 0.0, 1.0) * 65535.0).astype(np.uint16)


def first_channel(arr: np.ndarray) -> np.ndarray:
    """(H, W) view of channel 0: grey maps stored as RGB(A) carry the value in every colour."""
    return arr[..., 0] if arr.ndim == 3 else arr


def resample(arr: np.ndarray, width: int, height: int) -> np.ndarray:
    """Resize (H, W[, C]) to (height, width) with RESAMPLE_FILTER, keeping the dtype."""
    if arr.shape[1] == width and arr.shape[0] == height:
        return arr
    src = np.ascontiguousarray(arr if arr.ndim == 3 else arr[..., None])
    fmt = {np.dtype(np.uint8): "uint8", np.dtype(np.uint16): "uint16"}.get(src.dtype, "float")
    buf = oiio.ImageBuf(oiio.ImageSpec(src.shape[1], src.shape[0], src.shape[2], fmt))
    buf.set_pixels(oiio.ROI(), src)
    roi = oiio.ROI(0, width, 0, height, 0, 1, 0, src.shape[2])
    if width * height > src.shape[1] * src.shape[0]:  # enlarging: the tent is plain bilinear
        out = oiio.ImageBufAlgo.resample(buf, True, roi=roi)  # same result as resize, for less work
    else:
        out = oiio.ImageBufAlgo.resize(buf, filtername=RESAMPLE_FILTER, roi=roi)
    res = np.asarray(out.get_pixels(fmt)).reshape(height, width, src.shape[2])
    return res if arr.ndim == 3 else res[..., 0]


def target_size(shapes: list[tuple[int, int]]) -> tuple[int, int]:
    """(width, height) of the largest map by pixel count (first one wins a tie)."""
    h, w = max(shapes, key=lambda s: s[0] * s[1])
    return w, h


def arm_channel(src: np.ndarray, width: int, height: int) -> np.ndarray:
    """(height, width) uint8 ARM channel from a map's channel 0, resampled to the ARM's size."""
    return to_uint8(resample(first_channel(src), width, height))


def pack_arm(
    ao: np.ndarray | None, roughness: np.ndarray | None, metalness: np.ndarray | None
) -> np.ndarray:
    """(H, W, 3) uint8 ARM: R = AO (1 if None), G = roughness (1 if None), B = metal (0 if None).

    Inputs are (H, W) or (H, W, C) of any native type (channel 0 is used); maps of other sizes
    are resampled to the largest present one.
    """
    maps = {"ao": ao, "roughness": roughness, "metalness": metalness}
    present = [m for m in maps.values() if m is not None]
    if not present:
        raise ValueError("pack_arm needs at least one of ao, roughness, metalness")
    w, h = target_size([m.shape[:2] for m in present])
    out = np.empty((h, w, 3), dtype=np.uint8)

    def fill(i: int, role: str) -> None:
        src = maps[role]
        if src is None:
            out[..., i] = round(ARM_DEFAULTS[role] * 255)
        else:
            out[..., i] = arm_channel(src, w, h)

    with ThreadPoolExecutor(max_workers=3) as pool:  # numpy/OIIO release the GIL per channel
        list(pool.map(fill, range(3), ARM_LAYOUT))
    return out


def split_arm(arm: np.ndarray) -> dict[str, np.ndarray]:
    """The inverse of pack_arm: {'ao', 'roughness', 'metalness'} -> (H, W) views of R, G, B."""
    if arm.ndim != 3 or arm.shape[2] < 3:
        raise ValueError(f"an ARM map needs 3 channels, got shape {arm.shape}")
    return {role: arm[..., i] for i, role in enumerate(ARM_LAYOUT)}


def dx_to_gl(normal: np.ndarray) -> np.ndarray:
    """Flip the green channel (DirectX -Y to OpenGL +Y); exact for integer maps: G' = max - G."""
    out = np.array(normal, copy=True)
    if out.dtype == np.uint8 or out.dtype == np.uint16:
        out[..., 1] = np.iinfo(out.dtype).max - out[..., 1]
    else:
        out[..., 1] = 1.0 - out[..., 1]
    return out


def normal_rgb(normal: np.ndarray) -> np.ndarray:
    """(H, W, 3) from a normal map with 3+ channels (alpha dropped); grey maps are refused."""
    if normal.ndim != 3 or normal.shape[2] < 3:
        raise ValueError(f"a normal map needs 3 channels, got shape {normal.shape}")
    return normal[..., :3]


def guess_convention(normal: np.ndarray, height: np.ndarray) -> str | None:
    """'gl' or 'dx' from how green follows the height map's slope; None when unclear.

    In OpenGL maps green rises where height rises towards the top of the image (rows go
    down, so green correlates with +d(height)/d(row)); DirectX maps are the opposite.
    """
    n = normal_rgb(normal)
    h = first_channel(height)
    if n.shape[:2] != h.shape:
        h = resample(h, n.shape[1], n.shape[0])
    step = max(1, max(h.shape) // 512)  # a 512-ish grid is plenty for a sign
    g = n[::step, ::step, 1].astype(np.float32)
    dh = np.gradient(h[::step, ::step].astype(np.float32), axis=0)
    if g.std() == 0 or dh.std() == 0:
        return None
    corr = float(np.corrcoef(g.ravel(), dh.ravel())[0, 1])
    if abs(corr) < 0.2:
        return None
    return "gl" if corr > 0 else "dx"
