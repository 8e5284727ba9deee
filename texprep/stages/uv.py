"""UV stages ``uv.spherical``, ``uv.cylindrical``, ``uv.box``, ``uv.atlas``, ``uv.xatlas``, ``uv.as-is``, ``uv.auto``.

Each wraps texprep.geometry.unwrap.project + apply_layout: the mesh is split at the seams and
carries the new UVs in set ``uv_set`` (0 = TEXCOORD_0, the tiling set; 1 = TEXCOORD_1, e.g. an
atlas for baking). Tangents are not computed here: run the ``tangents`` stage after.
Isolation, timeout and the job's label come from the RunContext.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.geometry.atlas import AtlasOptions
from texprep.geometry.unwrap import AXES, METHODS
from texprep.geometry.xatlas_unwrap import XatlasOptions
from texprep.plain import plain
from texprep.registry import register
from texprep.stages.checks import need_mesh, one_of, positive
from texprep.types import Asset, Mesh, UVLayout

UV_SETS = (0, 1)


def _check_common(opts: Any) -> None:
    positive("tile_size", opts.tile_size)
    positive("texel_aspect", opts.texel_aspect)
    one_of("uv_set", opts.uv_set, UV_SETS)


def _check_around(opts: Any) -> None:
    positive("repeat", opts.repeat)
    one_of("axis", opts.axis, AXES)
    if opts.center is not None and (any(isinstance(c, bool) for c in opts.center) or not np.all(np.isfinite(opts.center))):
        raise InputError(f"center must be three finite numbers, got {opts.center}")


@dataclass(frozen=True)
class SphericalOptions:
    """tile_size / texel_aspect None: taken from the material (tile_size_m, width / height)."""

    tile_size: float | None = None  # world units per texture tile
    repeat: float | None = None  # tiles around the equator instead of tile_size
    center: tuple[float, float, float] | None = None
    axis: str = "auto"
    texel_aspect: float | None = None
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)
        _check_around(self)


@dataclass(frozen=True)
class CylindricalOptions:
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
    tile_size: float | None = None
    texel_aspect: float | None = None
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)


@dataclass(frozen=True)
class AtlasStageOptions:
    """texprep's fast charts: ``uv_space`` "tiles" (world-scaled) or "atlas" (packed, for baking)."""

    tile_size: float | None = None
    uv_space: str = "tiles"
    atlas: AtlasOptions | None = None  # chart bounds and packing ([stage.atlas] table)
    texel_aspect: float | None = None
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)
        one_of("uv_space", self.uv_space, ("tiles", "atlas"))


@dataclass(frozen=True)
class XatlasStageOptions:
    """``uv_space`` "tiles" (world-scaled charts) or "atlas" (packed into [0, 1], for baking)."""

    tile_size: float | None = None
    uv_space: str = "tiles"
    xatlas: XatlasOptions | None = None  # ChartOptions / PackOptions ([stage.xatlas] table)
    texel_aspect: float | None = None
    uv_set: int = 0

    def __post_init__(self) -> None:
        _check_common(self)
        one_of("uv_space", self.uv_space, ("tiles", "atlas"))


@dataclass(frozen=True)
class AsIsOptions:
    """No options: the UVs the model file already has."""


@dataclass(frozen=True)
class AutoOptions:
    """The method of ``methods`` with the lowest ``metric`` (L2, Linf, angle, area, isometric)."""

    methods: tuple[str, ...] = METHODS
    metric: str = "L2"
    tile_size: float | None = None
    texel_aspect: float | None = None
    uv_set: int = 0
    # each candidate takes those of these it understands (UnwrapOptions.for_method)
    repeat: float | None = None
    center: tuple[float, float, float] | None = None
    axis: str = "auto"
    caps: bool = False
    xatlas: XatlasOptions | None = None
    atlas: AtlasOptions | None = None
    uv_space: str = "tiles"

    def __post_init__(self) -> None:
        from texprep.geometry.unwrap import canonical_method
        from texprep.select import METRICS

        _check_common(self)
        _check_around(self)
        one_of("uv_space", self.uv_space, ("tiles", "atlas"))
        if not self.methods:
            raise InputError("methods must name at least one UV method")
        for m in self.methods:
            try:
                canonical_method(m)
            except InputError as exc:
                raise InputError(f"methods: {exc.message}") from None
        if self.metric.lower() not in (k.lower() for k in METRICS):
            raise InputError(f"metric must be one of {', '.join(METRICS)}, got {self.metric!r}")


def _tile_size(opts: Any, asset: Asset) -> float:
    if opts.tile_size is not None:
        return float(opts.tile_size)
    mat = asset.material
    return float(mat.tile_size_m) if mat is not None and mat.tile_size_m else 1.0


def _texel_aspect(opts: Any, asset: Asset) -> float:
    if getattr(opts, "texel_aspect", None) is not None:
        return float(opts.texel_aspect)
    if asset.material is not None:
        w, h = asset.material.resolution
        if w and h and w != h:  # a non-square tile: keep its texels square
            return w / h
    return 1.0


def unwrap_options(method: str, opts: Any, asset: Asset):
    """The UnwrapOptions of ``method`` from a stage's options and the material."""
    from texprep.geometry.unwrap import UnwrapOptions

    kw: dict[str, Any] = {}
    names = {f.name for f in fields(opts)}
    for name in ("repeat", "center", "axis", "caps", "xatlas", "atlas", "uv_space"):
        if name in names:
            kw[name] = getattr(opts, name)
    if method not in ("as-is",):
        kw["tile_size"] = _tile_size(opts, asset)
        kw["texel_aspect"] = _texel_aspect(opts, asset)
    return UnwrapOptions(method=method, **kw)


def run_ctx(asset: Asset, ctx: RunContext) -> RunContext:
    """The context with a label naming the model (xatlas's NativeCrash names it)."""
    from dataclasses import replace

    return replace(ctx, label=ctx.label or asset.meta.get("label") or asset.mesh.name)


def apply(asset: Asset, layout: UVLayout, uv_set: int, requested: str, options: Any,
          texel_aspect: float = 1.0) -> Asset:
    """Split ``asset``'s mesh along ``layout`` and put its UVs into set ``uv_set``."""
    mesh = asset.mesh
    if uv_set == 1 and mesh.uvs is None:
        raise InputError("uv_set 1 needs UV set 0 first: put a uv stage with uv_set = 0 before it", mesh.name)
    keep = mesh.uvs if uv_set == 1 else mesh.uvs1  # the other set, if the mesh has one
    if keep is None:
        out = _split(mesh, layout)
    else:
        before = mesh.source_vertex if mesh.source_vertex is not None else np.arange(mesh.n_vertices)
        out = _split_both(mesh, layout, uv_set, before)
    info = {"method": layout.method, "requested_method": requested, "options": plain(options),
            "uv_stats": dict(layout.stats), "seam_vertices": int(layout.stats.get("seam_vertices", 0))}
    if uv_set == 1:
        return asset.replace(mesh=out, meta={"uv1": info, "source_vertex": out.source_vertex})
    sources = mesh.n_vertices if mesh.source_vertex is None else int(mesh.source_vertex.max(initial=-1)) + 1
    meta = {**info, "texel_aspect": texel_aspect, "source_vertices": sources, "source_vertex": out.source_vertex}
    return asset.replace(mesh=out, uv_layout=layout, meta=meta)


def _split(mesh: Mesh, layout: UVLayout) -> Mesh:
    """geometry.layout.apply_layout plus source_vertex, built as one Mesh (one index check).

    Rows gathered with np.take (faster than fancy indexing for rows); no source_vertex yet
    means each vertex is its own source, so the layout's vmapping is it.
    """
    vm = layout.vmapping
    rows = [None if a is None else np.take(a, vm, axis=0) for a in (mesh.positions, mesh.normals)]
    for fresh in rows:  # new and ours alone: Mesh keeps them without a copy
        if fresh is not None:
            fresh.setflags(write=False)
    sv = vm if mesh.source_vertex is None else mesh.source_vertex[vm]
    return Mesh(positions=rows[0], indices=layout.indices, normals=rows[1], uvs=layout.uv, source_vertex=sv,
                name=mesh.name)


def _split_both(mesh: Mesh, layout: UVLayout, uv_set: int, before: np.ndarray) -> Mesh:
    """One vertex per (mesh vertex, layout vertex) pair at the corners: both UV sets stay intact."""
    corner_mesh = mesh.indices.ravel()
    corner_layout = layout.indices.ravel()
    _, first, inverse = np.unique(corner_layout * mesh.n_vertices + corner_mesh, return_index=True,
                                  return_inverse=True)
    src, lay = corner_mesh[first], corner_layout[first]
    new_uv = layout.uv[lay]
    uvs, uvs1 = (new_uv, mesh.uvs1[src]) if uv_set == 0 else (mesh.uvs[src], new_uv)
    return Mesh(
        positions=mesh.positions[src], indices=inverse.reshape(-1, 3),
        normals=None if mesh.normals is None else mesh.normals[src],
        uvs=uvs, uvs1=uvs1, source_vertex=before[src], name=mesh.name,
    )


def _model(asset: Asset | None, stage: str) -> Asset:
    """The asset of a uv stage, checked by the one rule every method applies (errors name the file)."""
    from texprep.geometry.validate import check_unwrappable

    need_mesh(asset, stage)
    check_unwrappable(asset.mesh, asset.meta.get("model") or asset.mesh.name)
    return asset


def _project(method: str, asset: Asset | None, opts: Any, ctx: RunContext) -> Asset:
    from texprep.geometry.unwrap import project

    _model(asset, f"uv.{method}")
    uo = unwrap_options(method, opts, asset)
    layout = project(asset.mesh, uo, ctx=run_ctx(asset, ctx), checked=True)  # _model checked it
    return apply(asset, layout, getattr(opts, "uv_set", 0), method, opts, uo.texel_aspect)


@register("uv.spherical", SphericalOptions)
def spherical(asset: Asset | None, options: SphericalOptions, ctx: RunContext) -> Asset:
    """Spherical projection around the principal axis (or ``axis``)."""
    return _project("spherical", asset, options, ctx)


@register("uv.cylindrical", CylindricalOptions)
def cylindrical(asset: Asset | None, options: CylindricalOptions, ctx: RunContext) -> Asset:
    """Cylindrical projection around the principal axis, optional planar caps."""
    return _project("cylindrical", asset, options, ctx)


@register("uv.box", BoxOptions)
def box(asset: Asset | None, options: BoxOptions, ctx: RunContext) -> Asset:
    """Box (tri-planar) projection: each face onto the plane of its dominant normal axis."""
    return _project("box", asset, options, ctx)


@register("uv.atlas", AtlasStageOptions)
def atlas(asset: Asset | None, options: AtlasStageOptions, ctx: RunContext) -> Asset:
    """texprep's fast charts: seeded regions merged under stretch bounds (docs/atlas.md)."""
    return _project("atlas", asset, options, ctx)


@register("uv.xatlas", XatlasStageOptions)
def xatlas(asset: Asset | None, options: XatlasStageOptions, ctx: RunContext) -> Asset:
    """xatlas charts (in a child process unless the run's isolate is off)."""
    return _project("xatlas", asset, options, ctx)


@register("uv.as-is", AsIsOptions)
def as_is(asset: Asset | None, options: AsIsOptions, ctx: RunContext) -> Asset:
    """Keep the model file's own UVs (InputError if it has none)."""
    from texprep.geometry.unwrap import UnwrapOptions, project

    _model(asset, "uv.as-is")
    if asset.mesh.uvs is None:
        raise InputError("model has no UVs, so there is nothing to keep as-is; pick a projection",
                         asset.meta.get("model") or asset.mesh.name)
    layout = project(asset.mesh, UnwrapOptions(method="as-is"), checked=True)
    return apply(asset, layout, 0, "as-is", options)


@register("uv.auto", AutoOptions)
def auto(asset: Asset | None, options: AutoOptions, ctx: RunContext) -> Asset:
    """Measure each of ``methods`` and keep the one with the lowest ``metric``."""
    from texprep.geometry.unwrap import canonical_method
    from texprep.select import auto_layout

    _model(asset, "uv.auto")
    methods = tuple(dict.fromkeys(canonical_method(m) for m in options.methods))
    base = unwrap_options("auto", options, asset)

    def options_for(method: str):
        return base.for_method(method if method != "as-is" else "box")

    layout = auto_layout(asset.mesh, methods, options.metric, options_for, run_ctx(asset, ctx))
    return apply(asset, layout, options.uv_set, "auto", options, base.texel_aspect)
