"""Displacement: move each welded vertex along its smooth normal by (h - midlevel) * scale.

``h`` is sampled bilinearly (wrapping: the map tiles) at each UV vertex; a welded vertex with
several UV copies (a seam) takes the **average** of their heights, so every copy moves to the
same place. The bake error compares the result with the displaced surface sampled at 4x the
density (docs/bake.md has the formulas).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texprep.errors import InputError
from texprep.geometry.normals import smooth_normals
from texprep.geometry.subdivide import Subdivided, _edges

DEFAULT_TEXELS_PER_VERTEX = 4.0  # auto level: about one vertex per 2x2 texels of the map


@dataclass(frozen=True)
class HeightMap:
    """Heights in [0, 1] as float64 (H, W), row 0 at the top of the image (v = 1)."""

    pixels: np.ndarray
    bit_depth: int
    path: Path | None = None

    @property
    def peak_to_peak(self) -> float:
        return float(self.pixels.max() - self.pixels.min())


def load_height(path: Path, bit_depth: int | None = None) -> HeightMap:
    """Channel 0 of a displacement map; NaN or heights outside [0, 1] are an InputError."""
    from texprep.ingest import imageio

    pixels, info = imageio.read(path, channels=1)
    h = pixels[..., 0]
    if h.dtype == np.uint16:
        h = h.astype(np.float64) / 65535.0
    elif h.dtype == np.uint8:
        h = h.astype(np.float64) / 255.0
    else:
        h = h.astype(np.float64)
        bad = int((~np.isfinite(h)).sum())
        if bad:
            raise InputError(f"displacement map has {bad} NaN or infinite heights", path)
        lo, hi = float(h.min()), float(h.max())
        if lo < 0.0 or hi > 1.0:
            raise InputError(f"displacement heights must lie in [0, 1], got [{lo:.4g}, {hi:.4g}]", path)
    return HeightMap(np.ascontiguousarray(h), bit_depth or info.bit_depth, path)


SAMPLE_BLOCK = 1 << 14  # samples per block: the temporaries stay in cache (elementwise: same bits)


def sample(height: HeightMap, uv: np.ndarray) -> np.ndarray:
    """Bilinear, wrapping samples at ``uv`` (tiles, OpenGL origin: v up; texel centres at +0.5)."""
    if len(uv) <= SAMPLE_BLOCK:
        return _sample(height, uv)
    out = np.empty(len(uv), np.result_type(height.pixels.dtype, uv.dtype))
    for lo in range(0, len(uv), SAMPLE_BLOCK):
        out[lo : lo + SAMPLE_BLOCK] = _sample(height, uv[lo : lo + SAMPLE_BLOCK])
    return out


def _sample(height: HeightMap, uv: np.ndarray) -> np.ndarray:
    hgt, wid = height.pixels.shape
    x = uv[:, 0] * wid - 0.5
    y = (1.0 - uv[:, 1]) * hgt - 0.5  # image rows run down, v runs up
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    xi0, row0 = _wrap(x0, wid), _wrap(y0, hgt) * wid
    xi1 = xi0 + 1
    xi1[xi1 == wid] = 0
    row1 = row0 + wid
    row1[row1 == hgt * wid] = 0
    p = height.pixels.reshape(-1)  # flat takes: cheaper than 2-D fancy indexing
    top = p.take(row0 + xi0) * (1 - fx) + p.take(row0 + xi1) * fx
    bottom = p.take(row1 + xi0) * (1 - fx) + p.take(row1 + xi1) * fx
    return top * (1 - fy) + bottom * fy


def _wrap(i: np.ndarray, n: int) -> np.ndarray:
    """Integer-valued floats ``i`` modulo ``n`` as indices (float floor: no int64 division)."""
    r = i - n * np.floor(i / n)
    r[r >= n] -= n  # a rounded quotient is off by one at most
    r[r < 0] += n
    return r.astype(np.intp)


def uv_area(uvs: np.ndarray, uv_faces: np.ndarray) -> float:
    """Total UV area in tiles squared (overlaps counted twice)."""
    t = uvs[uv_faces]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    return float(0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum())


def auto_level(s: Subdivided, map_size: tuple[int, int], texels_per_vertex: float, max_faces: int) -> tuple[int, dict]:
    """Smallest level with about one vertex per ``texels_per_vertex`` texels, capped by max_faces.

    texels covered = UV area (tiles^2) x W x H; a level-L mesh has about F x 4^L / 2 vertices.
    """
    faces = len(s.faces)
    if faces > max_faces:
        raise InputError(f"the model already has {faces:,} faces, more than max_faces {max_faces:,}")
    texels = uv_area(s.uvs, s.uv_faces) * map_size[0] * map_size[1]
    want = texels / texels_per_vertex
    level = 0
    while len(s.positions) + faces * (4**level - 1) / 2 < want and faces * 4 ** (level + 1) <= max_faces:
        level += 1
    capped = len(s.positions) + faces * (4**level - 1) / 2 < want
    return level, {"texels": texels, "wanted_vertices": want, "capped_by_max_faces": bool(capped)}


@dataclass(frozen=True)
class Displaced:
    """The displaced welded surface, its new normals, and the bake error numbers."""

    positions: np.ndarray  # welded, displaced
    normals: np.ndarray  # welded, recomputed after displacement
    offset: np.ndarray  # welded: signed distance moved along the smooth normal
    error: dict | None  # None when displace was asked not to measure


MAX_RELIEF = 10.0  # the farthest a vertex may move, in model sizes (bounding-box diagonals)


def check_relief(positions: np.ndarray, scale: float, midlevel: float, what: object = None) -> None:
    """Refuse, before any work, a scale that moves vertices more than MAX_RELIEF model sizes or
    out of float32 range (the glb's): 1e30 baked as "RMS inf", 1e300 printed numpy overflow
    warnings first (issue 22, B22). The worst case of a height in [0, 1] is used."""
    if not (math.isfinite(scale) and math.isfinite(midlevel)):
        raise InputError(f"scale and midlevel must be finite, got {scale}, {midlevel}", what)
    if not len(positions) or scale == 0:
        return
    lo, hi = positions.min(axis=0).astype(np.float64), positions.max(axis=0).astype(np.float64)
    size = float(np.linalg.norm(hi - lo))
    reach = abs(scale) * max(midlevel, 1.0 - midlevel)
    far = float(np.abs(np.concatenate([lo, hi])).max()) + reach
    if far >= float(np.finfo(np.float32).max) / 1e6:  # margin: normals and metrics square lengths
        raise InputError(f"scale {scale:g} moves vertices out of float32 range (up to {reach:.3g} model units)", what)
    if reach > MAX_RELIEF * size:
        raise InputError(f"scale {scale:g} moves vertices up to {reach:.3g} model units, {reach / size:.3g} times "
                         f"the model's size ({size:.3g}); at most {MAX_RELIEF:g} times is accepted", what)


def displace(s: Subdivided, height: HeightMap, scale: float, midlevel: float, measure: bool = True) -> Displaced:
    """Displace ``s``'s welded vertices; seam copies average their heights (one rule).

    ``measure``: compute the bake error now (else ``error`` is None and ``bake_error`` can be
    called later on the same inputs, e.g. in a thread beside the next stages).
    """
    check_relief(s.positions, scale, midlevel)
    n = len(s.positions)
    base_normals = smooth_normals(s.positions, s.faces)
    h_uv = sample(height, s.uvs)
    copies = np.bincount(s.uv_to_pos, minlength=n)
    h = np.bincount(s.uv_to_pos, h_uv, minlength=n) / np.maximum(copies, 1)
    offset = (h - midlevel) * scale
    pos = s.positions + base_normals * offset[:, None]
    normals = smooth_normals(pos, s.faces)
    error = bake_error(s, base_normals, pos, height, scale, midlevel) if measure else None
    return Displaced(pos, normals, offset, error)


def bake_error(s: Subdivided, base_normals: np.ndarray, baked: np.ndarray, height: HeightMap,
               scale: float, midlevel: float) -> dict:
    """RMS and max distance between the baked surface and the displaced surface at 4x density.

    The reference is one more (midpoint) level: at each edge midpoint m of the undisplaced mesh,
    r = m + n_m (h(uv_m) - midlevel) scale, n_m the normalised mean of the end normals, uv_m the
    face's corner UV midpoint; the baked surface there is the midpoint of the displaced edge.
    In two parts: ``error_reference`` needs only the undisplaced mesh (a job computes it while
    displace runs), ``error_against`` the baked positions.
    """
    return error_against(error_reference(s, base_normals, height), s, baked, height, scale, midlevel)


@dataclass(frozen=True)
class ErrorReference:
    """What the bake error needs of the undisplaced mesh: each edge's ends, mean normal, height."""

    a: np.ndarray
    b: np.ndarray
    normal: np.ndarray  # (E, 3) float32, unit
    height: np.ndarray  # (E,) the mean of the edge's slot samples


def error_reference(s: Subdivided, base_normals: np.ndarray, height: HeightMap) -> ErrorReference:
    """``bake_error``'s first part: edge midpoints' normals and sampled heights (no displacement)."""
    edges, slot_edge = _edges(s.faces, len(s.positions))
    a, b = edges[:, 0], edges[:, 1]
    f4 = np.float32  # a reported figure, not geometry: float32 halves the memory traffic
    bn = base_normals.astype(f4)
    nm = bn[a] + bn[b]
    nm /= np.maximum(np.sqrt(np.einsum("ij,ij->i", nm, nm)), 1e-30)[:, None]
    # uv at each face slot's midpoint (slot-major), averaged per edge (the seam rule again)
    uv, uf = s.uvs.astype(f4), s.uv_faces
    mid = np.empty((3, len(uf), 2), f4)
    for k in range(3):
        np.add(uv[uf[:, k]], uv[uf[:, (k + 1) % 3]], out=mid[k])
    mid *= 0.5
    slots = np.ascontiguousarray(slot_edge.T).ravel()
    h_slot = sample(HeightMap(height.pixels.astype(f4), height.bit_depth), mid.reshape(-1, 2))
    cnt = np.bincount(slots, minlength=len(edges))
    h = np.bincount(slots, h_slot, minlength=len(edges)) / np.maximum(cnt, 1)
    return ErrorReference(a, b, nm, h)


def error_against(ref: ErrorReference, s: Subdivided, baked: np.ndarray, height: HeightMap, scale: float,
                  midlevel: float) -> dict:
    """``bake_error``'s second part: the distances of the baked edge midpoints to the reference."""
    f4, a, b, nm = np.float32, ref.a, ref.b, ref.normal
    # r - b = n_m (h - midlevel) scale - (moved_a + moved_b) / 2: the edge midpoint m cancels
    moved = (baked - s.positions).astype(f4)
    diff = nm * ((ref.height - midlevel) * scale).astype(f4)[:, None] - 0.5 * (moved[a] + moved[b])
    d = np.sqrt(np.einsum("ij,ij->i", diff, diff)).astype(np.float64)
    amplitude = abs(scale) * height.peak_to_peak
    rms, mx = float(np.sqrt(np.mean(d * d))) if len(d) else 0.0, float(d.max()) if len(d) else 0.0
    return {
        "rms": rms, "max": mx, "amplitude": amplitude, "samples": int(len(d)),
        "rms_fraction": rms / amplitude if amplitude > 0 else 0.0,
        "max_fraction": mx / amplitude if amplitude > 0 else 0.0,
    }
