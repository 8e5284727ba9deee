"""UV stages ``uv.spherical``, ``uv.cylindrical``, ``uv.box``, ``uv.atlas``, ``uv.xatlas``, ``uv.as-is``, ``uv.auto``.

Each wraps texprep.geometry.unwrap.project + apply_layout: the mesh is split at the seams and
carries the new UVs in set ``uv_set`` (0 = TEXCOORD_0, the tiling set; 1 = TEXCOORD_1, e.g. an
atlas for baking). Tangents are not computed here: run the ``tangents`` stage after.
Their options are texprep.uv_options's (project()'s too); isolation, timeout and the job's
label come from the RunContext.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import need_mesh
from texprep.types import Asset, Mesh, UVInfo, UVLayout
from texprep.uv_options import (
    AsIsOptions,
    AtlasStageOptions,
    AutoOptions,
    BoxOptions,
    CylindricalOptions,
    SphericalOptions,
    XatlasStageOptions,
    candidate_options,
)


def resolved(opts: Any, asset: Asset) -> Any:
    """``opts`` with tile_size and texel_aspect filled in from the material where None."""
    return replace(opts, tile_size=_tile_size(opts, asset), texel_aspect=_texel_aspect(opts, asset))


def _tile_size(opts: Any, asset: Asset) -> float:
    if opts.tile_size is not None:
        return float(opts.tile_size)
    mat = asset.material
    return float(mat.tile_size_m) if mat is not None and mat.tile_size_m else 1.0


def _texel_aspect(opts: Any, asset: Asset) -> float:
    if opts.texel_aspect is not None:
        return float(opts.texel_aspect)
    if asset.material is not None:
        w, h = asset.material.resolution
        if w and h and w != h:  # a non-square tile: keep its texels square
            return w / h
    return 1.0


def run_ctx(asset: Asset, ctx: RunContext) -> RunContext:
    """The context with a label naming the model (xatlas's NativeCrash names it)."""
    return replace(ctx, label=ctx.label or asset.source.label or asset.mesh.name)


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
    sources = mesh.n_vertices if mesh.source_vertex is None else int(mesh.source_vertex.max(initial=-1)) + 1
    info = UVInfo(layout.method, requested, options, dict(layout.stats), int(layout.stats.get("seam_vertices", 0)),
                  texel_aspect, sources)
    if uv_set == 1:
        return asset.replace(mesh=out, uv1=info)
    return asset.replace(mesh=out, uv_layout=layout, uv=info)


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
    check_unwrappable(asset.mesh, asset.source.model or asset.mesh.name)
    return asset


def _project(method: str, asset: Asset | None, opts: Any, ctx: RunContext) -> Asset:
    from texprep.geometry.unwrap import project

    _model(asset, f"uv.{method}")
    full = resolved(opts, asset)
    layout = project(asset.mesh, full, ctx=run_ctx(asset, ctx), checked=True)  # _model checked it
    return apply(asset, layout, opts.uv_set, method, opts, full.texel_aspect)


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
    from texprep.geometry.unwrap import project

    _model(asset, "uv.as-is")
    if asset.mesh.uvs is None:
        raise InputError("model has no UVs, so there is nothing to keep as-is; pick a projection",
                         asset.source.model or asset.mesh.name)
    layout = project(asset.mesh, options, checked=True)
    return apply(asset, layout, 0, "as-is", options)


@register("uv.auto", AutoOptions)
def auto(asset: Asset | None, options: AutoOptions, ctx: RunContext) -> Asset:
    """Measure each of ``methods`` and keep the one with the lowest ``metric``."""
    from texprep.geometry.unwrap import canonical_method
    from texprep.select import auto_layout

    _model(asset, "uv.auto")
    methods = tuple(dict.fromkeys(canonical_method(m) for m in options.methods))
    base = resolved(options, asset)
    layout = auto_layout(asset.mesh, methods, options.metric, lambda m: candidate_options(base, m), run_ctx(asset, ctx))
    return apply(asset, layout, options.uv_set, "auto", options, base.texel_aspect)
