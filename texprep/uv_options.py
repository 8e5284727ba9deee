"""The options of each UV method: one model and one validation for the uv stages and project().

Above geometry (project() reads these records, it imports none of this) and beside selection
(auto's metric names are texprep.select's).

``SphericalOptions`` ... ``AutoOptions`` are what the registered stages ``uv.METHOD`` take
(texprep.stages.uv) and what ``texprep.geometry.unwrap.project`` computes from. ``tile_size``
and ``texel_aspect`` None mean "from the material" (its tile_size_m; its width / height, so a
non-square tile keeps square texels): the uv stage fills them in, project() reads None as 1.0.
``uv_options(method, **values)`` builds a method's options from keywords (a command's flags);
a value the method does not take is an InputError naming the methods that take it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from texprep.checks import one_of, positive
from texprep.errors import InputError
from texprep.geometry.atlas import AtlasOptions
from texprep.geometry.unwrap import AXES, METHODS, canonical_method
from texprep.geometry.xatlas_unwrap import XatlasOptions

UV_SETS = (0, 1)  # 0 = TEXCOORD_0, the tiling set; 1 = TEXCOORD_1, e.g. an atlas for baking
UV_SPACES = ("tiles", "atlas")  # world-scaled tiles, or charts packed into [0, 1]


def _check_common(opts: Any) -> None:
    positive("tile_size", opts.tile_size)
    positive("texel_aspect", opts.texel_aspect)
    one_of("uv_set", opts.uv_set, UV_SETS)


def _check_around(opts: Any) -> None:
    positive("repeat", opts.repeat)
    one_of("axis", opts.axis, AXES)
    c = opts.center
    if c is not None and (len(c) != 3 or any(isinstance(v, bool) for v in c) or not np.all(np.isfinite(c))):
        raise InputError(f"center must be three finite numbers, got {c}")


@dataclass(frozen=True)
class SphericalOptions:
    """Spherical projection around the principal axis (or ``axis``)."""

    method: ClassVar[str] = "spherical"
    tile_size: float | None = None  # world units per texture tile
    repeat: float | None = None  # tiles around the equator instead of tile_size
    center: tuple[float, float, float] | None = None
    axis: str = "auto"
    texel_aspect: float | None = None  # texture width / height: v is scaled by it
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)
        _check_around(self)


@dataclass(frozen=True)
class CylindricalOptions:
    """Cylindrical projection around the principal axis (or ``axis``), optional planar caps."""

    method: ClassVar[str] = "cylindrical"
    tile_size: float | None = None
    repeat: float | None = None
    center: tuple[float, float, float] | None = None
    axis: str = "auto"
    caps: bool = False  # planar caps on faces that face along the axis
    texel_aspect: float | None = None
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)
        _check_around(self)


@dataclass(frozen=True)
class BoxOptions:
    """Box (tri-planar) projection: each face onto the plane of its dominant normal axis."""

    method: ClassVar[str] = "box"
    tile_size: float | None = None
    texel_aspect: float | None = None
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)


@dataclass(frozen=True)
class AtlasStageOptions:
    """texprep's fast charts: ``uv_space`` "tiles" (world-scaled) or "atlas" (packed, for baking)."""

    method: ClassVar[str] = "atlas"
    tile_size: float | None = None
    uv_space: str = "tiles"
    atlas: AtlasOptions | None = None  # chart bounds and packing ([stage.atlas] table)
    texel_aspect: float | None = None
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)
        one_of("uv_space", self.uv_space, UV_SPACES)


@dataclass(frozen=True)
class XatlasStageOptions:
    """``uv_space`` "tiles" (world-scaled charts) or "atlas" (packed into [0, 1], for baking)."""

    method: ClassVar[str] = "xatlas"
    tile_size: float | None = None
    uv_space: str = "tiles"
    xatlas: XatlasOptions | None = None  # ChartOptions / PackOptions ([stage.xatlas] table)
    texel_aspect: float | None = None
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)
        one_of("uv_space", self.uv_space, UV_SPACES)


@dataclass(frozen=True)
class AsIsOptions:
    """No options: the UVs the model file already has."""

    method: ClassVar[str] = "as-is"


@dataclass(frozen=True)
class AutoOptions:
    """The method of ``methods`` with the lowest ``metric`` (L2, Linf, angle, area, isometric);
    each candidate takes those of the other values it understands (``candidate_options``)."""

    method: ClassVar[str] = "auto"
    methods: tuple[str, ...] = METHODS
    metric: str = "L2"
    tile_size: float | None = None
    texel_aspect: float | None = None
    uv_set: int = 0
    repeat: float | None = None
    center: tuple[float, float, float] | None = None
    axis: str = "auto"
    caps: bool = False
    xatlas: XatlasOptions | None = None
    atlas: AtlasOptions | None = None
    uv_space: str = "tiles"

    def __post_init__(self) -> None:
        from texprep.select import METRICS

        _check_common(self)
        _check_around(self)
        one_of("uv_space", self.uv_space, UV_SPACES)
        if not self.methods:
            raise InputError("methods must name at least one UV method")
        for m in self.methods:
            try:
                canonical_method(m)
            except InputError as exc:
                raise InputError(f"methods: {exc.message}") from None
        if self.metric.lower() not in (k.lower() for k in METRICS):
            raise InputError(f"metric must be one of {', '.join(METRICS)}, got {self.metric!r}")


UVOptions = (SphericalOptions | CylindricalOptions | BoxOptions | AtlasStageOptions | XatlasStageOptions
             | AsIsOptions | AutoOptions)
OPTIONS: dict[str, type] = {c.method: c for c in (SphericalOptions, CylindricalOptions, BoxOptions, AtlasStageOptions,
                                                   XatlasStageOptions, AsIsOptions, AutoOptions)}

_AROUND = "{name} applies to the spherical and cylindrical methods only"
# a value some methods take: (its unset value, the error for a method that does not)
_ONLY: dict[str, tuple[Any, str]] = {
    "repeat": (None, _AROUND), "center": (None, _AROUND), "axis": ("auto", _AROUND),
    "caps": (False, "caps apply to the cylindrical method only"),
    "xatlas": (None, "xatlas options apply to the xatlas method only"),
    "atlas": (None, "atlas options apply to the atlas method only"),
    "uv_space": ("tiles", "uv_space 'atlas' needs a chart method (atlas or xatlas)"),
    "tile_size": (None, "{name} applies to the projections only"), "texel_aspect": (None, "{name} applies to the projections only"),
    "uv_set": (0, "{name} applies to the projections only"),
}


def uv_options(method: str, **values: Any) -> UVOptions:
    """The options of ``method`` (any spelling canonical_method reads) from ``values``; values
    at their unset default are dropped where the method does not take them (a command passes
    every flag), any other value it does not take is an InputError naming the parameter."""
    method = canonical_method(method)
    cls = OPTIONS[method]
    takes = {f.name for f in fields(cls)}
    kept = {}
    for name, value in values.items():
        if name in takes:
            kept[name] = value
            continue
        if name not in _ONLY:
            raise InputError(f"unknown UV option {name!r}")
        if name == "uv_space":
            one_of("uv_space", value, UV_SPACES)
        unset, rule = _ONLY[name]
        if (value is not None) if unset is None else (value != unset):
            raise InputError(f"{rule.format(name=name)}, not {method}")
    return cls(**kept)


def candidate_options(options: AutoOptions, method: str) -> UVOptions:
    """Auto's ``options`` for one candidate ``method``: the values that method takes (as-is: none;
    uv_space only for the chart methods, which are the ones with the field)."""
    cls = OPTIONS[canonical_method(method)]
    return cls(**{f.name: getattr(options, f.name) for f in fields(cls)})
