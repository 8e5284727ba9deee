"""The options of the ``bake.transfer`` stage (and ``texprep transfer``), checked up front."""

from __future__ import annotations

from dataclasses import dataclass

from texprep.context import template_fields
from texprep.errors import InputError

METHODS = ("atlas", "xatlas", "box", "cylindrical", "spherical")
MAX_SIZE = 4096  # 4 half-float targets + their float32 copies: about 1.5 GB at 4096²


def _whole(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)  # True == 1, but a flag is not a count


@dataclass(frozen=True)
class TransferOptions:
    """``size`` (texels, a power of two) or ``texel_density`` (texels per model unit) or, with
    neither, the source's own median density; ``padding`` texels between charts; ``bake_ao``
    multiplies geometry AO (``ao_rays`` directions, ``ao_distance`` model units, None: no
    limit) into the occlusion; ``measure`` renders old vs new (6 views)."""

    method: str = "atlas"
    size: int | None = None
    texel_density: float | None = None
    max_size: int = 2048
    padding: int = 8
    bake_ao: bool = False
    ao_rays: int = 64
    ao_distance: float | None = None
    measure: bool = True
    measure_size: int = 384
    name: str | None = None  # output file template (None: the run's)

    def __post_init__(self) -> None:
        if self.method not in METHODS:  # (texprep.stages.checks would import every stage: a cycle)
            raise InputError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        for key in ("size", "max_size"):
            v = getattr(self, key)
            if v is not None and (not _whole(v) or v < 16 or v > MAX_SIZE or v & (v - 1)):
                raise InputError(f"{key} must be a power of two in [16, {MAX_SIZE}], got {v!r}")
        if self.size is not None and self.texel_density is not None:
            raise InputError("give size or texel_density, not both")
        for key in ("texel_density", "ao_distance"):
            v = getattr(self, key)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < float("inf")):
                raise InputError(f"{key} must be a positive number, got {v!r}")
        if not _whole(self.padding) or not 0 <= self.padding <= 64:
            raise InputError(f"padding must be a whole number of texels in [0, 64], got {self.padding!r}")
        if not _whole(self.ao_rays) or not 4 <= self.ao_rays <= 1024:
            raise InputError(f"ao_rays must be a whole number in [4, 1024], got {self.ao_rays!r}")
        if not _whole(self.measure_size) or not 64 <= self.measure_size <= 2048:
            raise InputError(f"measure_size must be a whole number of pixels in [64, 2048], got {self.measure_size!r}")
        if self.name is not None:
            template_fields(self.name)
            if not self.name.lower().endswith(".glb"):
                raise InputError(f"name must end in .glb, got {self.name!r}")
