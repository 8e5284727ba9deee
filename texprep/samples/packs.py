"""A procedural, deterministic Poly Haven-style texture pack (no downloads, any size)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from texprep.ingest import imageio


def _res_label(size: int) -> str:
    return f"{size // 1024}k" if size % 1024 == 0 else f"{size}px"


def sample_height(size: int, seed: int = 0) -> np.ndarray:
    """(size, size) float64 height in [0, 1]: bevelled tiles in a 4x4 grid plus fine noise."""
    t = (np.arange(size) + 0.5) / size * 4.0
    fx = np.abs(np.mod(t, 1.0) - 0.5)  # 0 at tile centre, 0.5 at the grout
    tiles = np.clip((0.5 - np.maximum(fx[None, :], fx[:, None])) / 0.08, 0.0, 1.0)
    noise = np.random.default_rng(seed).random((size // 8 + 1, size // 8 + 1))
    fine = np.kron(noise, np.ones((8, 8)))[:size, :size]
    return np.clip(0.85 * tiles + 0.15 * fine, 0.0, 1.0)


def gl_normal(height: np.ndarray, strength: float = 4.0) -> np.ndarray:
    """(H, W, 3) uint8 OpenGL (+Y up) normal map of ``height`` (image rows run down)."""
    d_row, d_col = np.gradient(height * strength)
    n = np.stack([-d_col, d_row, np.ones_like(height)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.round((n * 0.5 + 0.5) * 255.0).astype(np.uint8)


def _write_jpeg(path: Path, pixels: np.ndarray) -> None:
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], "uint8")
    spec.attribute("Compression", "jpeg:92")
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(np.ascontiguousarray(pixels))
    out.close()


def write_sample_pack(
    out_dir: str | Path,
    *,
    name: str = "sample_tiles",
    size: int = 256,
    normal: str = "dx",
    albedo_format: str = "jpg",
    seed: int = 0,
) -> Path:
    """Write ``<name>_{diff,nor_dx|nor_gl,rough,metal,ao,disp}_<res>`` into ``out_dir``.

    Deterministic for a given (size, seed). Albedo is 8-bit sRGB JPEG or PNG, normal 8-bit
    PNG in the asked convention, rough/metal/ao 8-bit grey PNG, displacement 16-bit grey PNG.
    """
    if normal not in ("gl", "dx") or albedo_format not in ("jpg", "png"):
        raise ValueError("normal must be 'gl' or 'dx', albedo_format 'jpg' or 'png'")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res = _res_label(size)
    h = sample_height(size, seed)
    tile = h > 0.5
    albedo = np.where(tile[..., None], [176, 96, 64], [200, 196, 188]) * (0.8 + 0.2 * h[..., None])
    albedo = np.clip(albedo, 0, 255).astype(np.uint8)
    nrm = gl_normal(h)
    if normal == "dx":
        nrm[..., 1] = 255 - nrm[..., 1]
    rough = np.round(255 * (0.35 + 0.5 * (1.0 - h))).astype(np.uint8)
    metal = np.where(tile, 0, 255).astype(np.uint8)  # grout is "metal" so B is not constant
    ao = np.round(255 * (0.55 + 0.45 * h)).astype(np.uint8)
    disp = np.round(h * 65535.0).astype(np.uint16)
    stem = f"{out}/{name}"
    if albedo_format == "jpg":
        _write_jpeg(Path(f"{stem}_diff_{res}.jpg"), albedo)
    else:
        imageio.write(f"{stem}_diff_{res}.png", albedo)
    imageio.write(f"{stem}_nor_{normal}_{res}.png", nrm)
    imageio.write(f"{stem}_rough_{res}.png", rough[..., None])
    imageio.write(f"{stem}_metal_{res}.png", metal[..., None])
    imageio.write(f"{stem}_ao_{res}.png", ao[..., None])
    imageio.write(f"{stem}_disp_{res}.png", disp[..., None])
    return out
