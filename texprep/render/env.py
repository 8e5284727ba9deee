"""Environments (equirectangular HDR/EXR or generated) and their image-based lighting.

Direction <-> pixel: row 0 is straight up; a pixel at (row, col) of an H x W map looks along
theta = pi (row + 1/2) / H from +y, phi = 2 pi (col + 1/2) / W - pi, d = (sin t cos p, cos t,
sin t sin p) (so u = atan2(z, x) / 2 pi + 1/2, as shaders/common.glsl). The lighting of one
environment (SH irradiance, GGX prefiltered mip chain, split-sum table) is computed once and
cached on disk under its content hash (docs/render.md).
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from texprep.errors import InputError

IBL_VERSION = "3"  # part of the cache key: bump when the precompute changes
SPEC_WIDTH = 512  # level 0 of the prefiltered chain (512 x 256); level i has roughness i / (L-1)
SPEC_LEVELS = 6
LUT_SIZE = 128
SAMPLES = 512
MAX_ENV_PIXELS = 64 * 1024 * 1024
SH_MIN_ROWS = 32  # rows the SH quadrature integrates at least (2 rows leave band 2 at -0.5)


@dataclass(frozen=True, eq=False)
class Environment:
    """A linear-light equirectangular map (H, W, 3) float32, H = W / 2, and its content hash."""

    pixels: np.ndarray = field(repr=False)
    name: str

    def __post_init__(self) -> None:
        px = np.ascontiguousarray(self.pixels, dtype=np.float32)
        if px.ndim != 3 or px.shape[2] != 3 or px.shape[0] < 2 or px.shape[1] < 4:
            raise ValueError(f"environment pixels must be (H, W, 3), got {px.shape}")
        px.setflags(write=False)
        object.__setattr__(self, "pixels", px)

    @property
    def key(self) -> str:
        """sha256 of the pixels and shape (the IBL cache key)."""
        h = hashlib.sha256(f"{self.pixels.shape}".encode())
        h.update(self.pixels.tobytes())
        return h.hexdigest()


def directions(height: int, width: int) -> np.ndarray:
    """Unit direction of every pixel centre, (H, W, 3)."""
    theta = np.pi * (np.arange(height) + 0.5) / height
    phi = 2 * np.pi * (np.arange(width) + 0.5) / width - np.pi
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    return np.stack(np.broadcast_arrays(st * np.cos(phi), ct, st * np.sin(phi)), axis=-1)


def pixel_of(direction: np.ndarray, height: int, width: int) -> tuple[int, int]:
    """(row, col) of the pixel that looks along ``direction``."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    u = np.arctan2(d[2], d[0]) / (2 * np.pi) + 0.5
    v = np.arccos(np.clip(d[1], -1, 1)) / np.pi
    return min(int(v * height), height - 1), min(int(u * width), width - 1)


def uniform_environment(color: tuple[float, float, float] = (1.0, 1.0, 1.0), size: int = 64) -> Environment:
    """The same radiance from every direction (the white furnace)."""
    px = np.broadcast_to(np.asarray(color, np.float32), (size // 2, size, 3))
    return Environment(px, f"uniform {tuple(float(c) for c in color)}")


def sky_environment(width: int = 512) -> Environment:
    """A generated sky: blue zenith, pale horizon, brown ground and a small bright sun."""
    d = directions(width // 2, width)
    y = d[..., 1:2]
    sky = np.where(y > 0, (1 - y) * np.array([0.9, 0.95, 1.0]) + y * np.array([0.25, 0.45, 0.9]),
                   np.array([0.35, 0.28, 0.2]) * (0.6 + 0.4 * (1 + y)))
    sun = np.array([0.5, 0.6, 0.62])
    sun = sun / np.linalg.norm(sun)
    glow = np.clip(d @ sun, 0, 1)[..., None]
    px = sky + np.where(glow > np.cos(np.radians(2.0)), 60.0, 0.0) + 0.8 * glow ** 32
    return Environment(px.astype(np.float32), "generated sky")


def load_environment(path: str | Path) -> Environment:
    """An equirectangular .hdr/.exr (any image OpenImageIO reads) as an Environment."""
    from texprep.ingest import imageio

    path = Path(path)
    if path.is_dir():
        return load_cubemap(path)
    if not path.exists():
        raise InputError("no such environment map", path)
    px = _linear(imageio.read(path, max_pixels=MAX_ENV_PIXELS)[0])
    h, w = px.shape[:2]
    if abs(w - 2 * h) > 1:
        raise InputError(f"an equirectangular map is twice as wide as tall, this one is {w}x{h}", path)
    if not np.isfinite(px).all():
        raise InputError("the environment map holds NaN or infinite pixels", path)
    return Environment(_at_least_2x4(np.maximum(px, 0.0)), path.name)


def _at_least_2x4(px: np.ndarray) -> np.ndarray:
    """A map smaller than 2x4 (a 1x1 is a valid uniform environment) with its pixels repeated up to
    that size, which the equirectangular lookups need (issue 22, B11)."""
    h, w = px.shape[:2]
    return np.repeat(np.repeat(px, -(-2 // h), axis=0), -(-4 // w), axis=1) if h < 2 or w < 4 else px


def _linear(px: np.ndarray) -> np.ndarray:
    """Float RGB in linear light (8-bit images are taken as sRGB)."""
    if px.dtype == np.uint8:
        px = (px.astype(np.float32) / 255.0) ** 2.2  # an LDR panorama: undo its sRGB curve roughly
    elif px.dtype == np.uint16:
        px = px.astype(np.float32) / 65535.0
    px = px.astype(np.float32)
    if px.shape[2] == 1:
        px = np.repeat(px, 3, axis=2)
    return px[..., :3]


# the two file-name conventions of six-face cubemaps, in the order +x -x +y -y +z -z
FACE_NAMES = (("posx", "negx", "posy", "negy", "posz", "negz"), ("px", "nx", "py", "ny", "pz", "nz"))


def load_cubemap(folder: str | Path) -> Environment:
    """A folder of six faces (posx/negx/... or px/nx/...) resampled to an equirectangular map.

    Faces follow the OpenGL cube map layout (row 0 of each image at t = 0): for +x the face
    coordinates are (s, t) = (-z, -y) / |x|, -x (z, -y), +y (x, z), -y (x, -z), +z (x, -y),
    -z (-x, -y), each mapped from [-1, 1] to [0, 1].
    """
    from texprep.ingest import imageio

    folder = Path(folder)
    files = {p.stem.lower(): p for p in folder.iterdir() if p.is_file()}
    for names in FACE_NAMES:
        if all(n in files for n in names):
            break
    else:
        raise InputError("a cubemap folder needs six faces named posx, negx, posy, negy, posz, negz "
                         "(or px, nx, py, ny, pz, nz)", folder)
    faces = []
    for n in names:
        px = _linear(imageio.read(files[n], max_pixels=MAX_ENV_PIXELS)[0])
        if px.shape[0] != px.shape[1] or (faces and px.shape != faces[0].shape):
            raise InputError(f"cubemap faces must be square and the same size, {files[n].name} is "
                             f"{px.shape[1]}x{px.shape[0]}", files[n])
        faces.append(px)
    size = faces[0].shape[0]
    width = int(min(4 * size, 2048))
    d = directions(width // 2, width)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    ax = np.argmax(np.abs(d), axis=-1) * 2 + (np.take_along_axis(d, np.argmax(np.abs(d), axis=-1)[..., None], -1)[..., 0] < 0)
    out = np.zeros((width // 2, width, 3), np.float32)
    table = ((-z, -y, x), (z, -y, -x), (x, z, y), (x, -z, -y), (x, -y, z), (-x, -y, -z))
    for f, (sc, tc, ma) in enumerate(table):
        sel = ax == f
        s_ = np.clip(((sc[sel] / ma[sel]) + 1) / 2 * size, 0, size - 1).astype(np.int64)
        t_ = np.clip(((tc[sel] / ma[sel]) + 1) / 2 * size, 0, size - 1).astype(np.int64)
        out[sel] = faces[f][t_, s_]
    return Environment(out, folder.name)


# --- lighting -----------------------------------------------------------------------------------


def sh9(env: Environment) -> np.ndarray:
    """The 9 spherical-harmonic coefficients (9, 3) of the radiance, solid-angle weighted."""
    px = env.pixels
    k = -(-SH_MIN_ROWS // px.shape[0])  # a tiny map is integrated as the piecewise-constant one it is
    if k > 1:
        px = np.repeat(np.repeat(px, k, axis=0), k, axis=1)
    h, w = px.shape[:2]
    d = directions(h, w)
    theta = np.pi * (np.arange(h) + 0.5) / h
    dw = (2 * np.pi / w) * (np.pi / h) * np.sin(theta)[:, None]  # solid angle of each pixel
    dw = dw * (4 * np.pi / (w * dw.sum()))  # the solid angles sum to 4 pi exactly (2 rows: 11 % over)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    basis = np.stack([
        0.282095 * np.ones_like(x), 0.488603 * y, 0.488603 * z, 0.488603 * x,
        1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3 * z * z - 1), 1.092548 * x * z,
        0.546274 * (x * x - y * y),
    ], axis=-1)
    return np.einsum("hwk,hwc,hw->kc", basis, px.astype(np.float64), dw)


@dataclass(frozen=True, eq=False)
class Lighting:
    """Image-based lighting of one environment: SH (9, 3), specular levels, BRDF table."""

    sh: np.ndarray
    specular: tuple[np.ndarray, ...]  # level i: (256 >> i, 512 >> i, 3), roughness i / (L - 1)
    lut: np.ndarray  # (LUT_SIZE, LUT_SIZE, 3): rows = roughness, cols = N.V; F0 scale, bias, IOR 1.5


def _render_quad(fragment: str, size: tuple[int, int], uniforms: dict, textures: dict | None = None) -> np.ndarray:
    from texprep.render import gl

    ctx = gl.context()
    prog = gl.program("quad.vert", fragment)
    for k, v in uniforms.items():
        if k in prog:
            prog[k].value = v
    for unit, (name, tex) in enumerate((textures or {}).items()):
        tex.use(unit)
        if name in prog:
            prog[name].value = unit
    fbo = ctx.simple_framebuffer(size, components=4, dtype="f4")
    try:
        fbo.use()
        fbo.clear()
        vao = ctx.vertex_array(prog, [(gl.quad(), "2f", "in_pos")])
        vao.render()
        data = np.frombuffer(fbo.read(components=4, dtype="f4"), dtype=np.float32)
        vao.release()
    finally:
        fbo.release()
    # glReadPixels gives the bottom row first: flip so row 0 is the top (NDC y = +1)
    return data.reshape(size[1], size[0], 4)[::-1].copy()


def env_texture(pixels: np.ndarray, mipmaps: bool = True):
    """A float RGB texture of an equirectangular map (row 0 = up; repeat in u)."""
    import moderngl

    from texprep.render import gl

    h, w = pixels.shape[:2]
    tex = gl.context().texture((w, h), 3, np.ascontiguousarray(pixels, np.float32).tobytes(), dtype="f4")
    tex.repeat_x, tex.repeat_y = True, False
    if mipmaps:
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    return tex


def _compute(env: Environment) -> Lighting:
    src = env_texture(env.pixels)
    levels = []
    try:
        for i in range(SPEC_LEVELS):
            w = max(SPEC_WIDTH >> i, 8)
            rough = i / (SPEC_LEVELS - 1)
            # prefilter.frag puts theta = 0 at NDC y = +1, which _render_quad returns as row 0
            out = _render_quad("prefilter.frag", (w, w // 2), {"roughness": rough, "n_samples": 1 if i == 0 else SAMPLES,
                               "src_texels": float(env.pixels.shape[0] * env.pixels.shape[1])}, {"env_map": src})
            levels.append(out[:, :, :3].copy())
    finally:
        src.release()
    lut = _render_quad("brdf_lut.frag", (LUT_SIZE, LUT_SIZE), {"n_samples": SAMPLES})[::-1, :, :3].copy()
    return Lighting(sh9(env).astype(np.float32), tuple(levels), lut)


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/texprep/ibl`` (else ~/.cache/texprep/ibl)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "texprep" / "ibl"


def lighting(env: Environment, cache_dir: str | Path | None = None) -> Lighting:
    """The IBL of ``env``: loaded from ``cache_dir/ibl-<hash>.npz`` or computed and stored there."""
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"ibl-{hashlib.sha256((IBL_VERSION + env.key).encode()).hexdigest()[:24]}.npz"
    if path.is_file():
        try:
            with np.load(path) as z:
                return Lighting(z["sh"], tuple(z[f"spec{i}"] for i in range(SPEC_LEVELS)), z["lut"])
        except (OSError, ValueError, KeyError):
            pass  # a broken cache entry is recomputed and replaced
    result = _compute(env)
    buf = io.BytesIO()
    np.savez(buf, sh=result.sh, lut=result.lut, **{f"spec{i}": s for i, s in enumerate(result.specular)})
    try:
        from texprep.atomic import write_bytes

        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes(path, buf.getvalue())
    except (OSError, InputError):
        pass  # a read-only cache only costs the precompute next time
    return result
