"""WebOptions: the one options model of the web output (stage ``export.web``, ``texprep optimize``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from texprep.errors import InputError

TEXTURES = ("webp", "avif", "png", "keep")


@dataclass(frozen=True)
class WebOptions:
    """What the web output does (docs/web.md has each option with its measured effect).

    ``meshopt``: EXT_meshopt_compression streams; ``fallback``: its fallback form (plain views
    kept, extension only used) instead of the required form. ``quantize``: KHR_mesh_quantization,
    positions on a ``position_bits`` grid (14: off by at most sqrt(3)/2 of a step of E / 16382;
    16 is export.glb's grid).
    ``reorder``: vertex-cache + vertex-fetch order (meshoptimizer) before encoding. ``filters``:
    normals and tangents through meshopt's OCTAHEDRAL filter (8-bit). ``simplify_error``: drop
    triangles while the surface moves less than this fraction of the mesh's extent (seams, borders
    locked, no UV flip; glTF-Transform's optimize default, 1e-4); None or 0: keep every triangle.
    ``textures``: webp | avif | png | keep; ``quality`` 1..100 for colour and data maps,
    ``normal_quality`` for normal maps (None: lossless). ``max_texture``: longest side in pixels
    (None: as they are). ``lod``: ratios of the triangle count, each in (0, 1), e.g. (0.5, 0.25),
    written as MSFT_lod levels in the same glb (docs/web.md says why one file).
    """

    meshopt: bool = True
    fallback: bool = False
    quantize: bool = True
    reorder: bool = True
    filters: bool = True
    simplify_error: float | None = 1e-4
    position_bits: int = 14
    textures: Literal["webp", "avif", "png", "keep"] = "webp"
    quality: int = 80
    normal_quality: int | None = 80
    max_texture: int | None = None
    lod: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("meshopt", "fallback", "quantize", "reorder", "filters"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.textures not in TEXTURES:
            raise InputError(f"textures must be one of {', '.join(TEXTURES)}, got {self.textures!r}")
        for name in ("quality", "normal_quality"):
            value = getattr(self, name)
            if value is None and name == "normal_quality":
                continue
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 100:
                raise InputError(f"{name} must be a whole number 1..100, got {value!r}")
        if self.max_texture is not None and (isinstance(self.max_texture, bool) or not isinstance(self.max_texture, int)
                                             or self.max_texture < 4):
            raise InputError(f"max_texture must be a whole number >= 4, got {self.max_texture!r}")
        if self.simplify_error is not None and (isinstance(self.simplify_error, bool) or not isinstance(
                self.simplify_error, (int, float)) or not 0 <= self.simplify_error < 1):
            raise InputError(f"simplify_error must be a number in [0, 1) or none, got {self.simplify_error!r}")
        if isinstance(self.position_bits, bool) or self.position_bits not in range(8, 17):
            raise InputError(f"position_bits must be a whole number 8..16, got {self.position_bits!r}")
        lod = tuple(self.lod)
        if any(isinstance(r, bool) or not isinstance(r, (int, float)) or not 0 < r < 1 for r in lod):
            raise InputError(f"lod ratios must be numbers between 0 and 1, got {list(lod)!r}")
        if list(lod) != sorted(set(lod), reverse=True):
            raise InputError(f"lod ratios must be distinct and decreasing, got {list(lod)!r}")
        object.__setattr__(self, "lod", tuple(float(r) for r in lod))


def parse_lod(text: str | None) -> tuple[float, ...]:
    """``"0.5,0.25"`` -> (0.5, 0.25); empty or None -> ()."""
    if not text:
        return ()
    try:
        return tuple(float(t) for t in text.split(","))
    except ValueError:
        raise InputError(f"lod takes ratios separated by commas (e.g. 0.5,0.25), got {text!r}") from None
