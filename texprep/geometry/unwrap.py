"""Unwrap: one entry point over every UV method, then seam split + MikkTSpace tangents.

``project`` returns the bare UVLayout; ``unwrap`` returns a new Asset whose mesh is split at the
seams, carries UVs and tangents, and remembers which source vertex each new vertex copies.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from texprep.errors import InputError
from texprep.geometry.validate import check_unwrappable  # one rule for every method
from texprep.types import Asset, Mesh, UVLayout

# the one method vocabulary of unwrap, report and auto (docs/unwrap.md, "Methods")
METHODS = ("spherical", "cylindrical", "box", "xatlas")  # projections: they make new UVs
AS_IS = "as-is"  # keep the UVs the file already has
AUTO = "auto"  # pick the projection with the lowest L2 stretch (texprep.report.best)
METHOD_CHOICES = (*METHODS, AS_IS, AUTO)
ALIASES = {"file": AS_IS, "asis": AS_IS, "as_is": AS_IS}
AXES = ("auto", "x", "y", "z")


def canonical_method(name: str) -> str:
    """A method name as every command spells it (``file`` -> ``as-is``); InputError if unknown."""
    key = str(name).strip().lower()
    key = ALIASES.get(key, key)
    if key not in METHOD_CHOICES:
        raise InputError(f"unknown UV method {name!r}; choose one of {', '.join(METHOD_CHOICES)}")
    return key


@dataclass(frozen=True)
class UnwrapOptions:
    """Every option of every method, checked before any work is done."""

    method: str = "spherical"
    tile_size: float = 1.0
    repeat: float | None = None
    center: tuple[float, float, float] | None = None
    axis: str = "auto"
    caps: bool = False
    xatlas: Any = None  # texprep.geometry.xatlas_unwrap.XatlasOptions
    uv_space: str = "tiles"
    isolate: bool = True
    timeout: float | None = None
    tangents: bool = True
    texel_aspect: float = 1.0  # texture width / height: v is scaled by it so texels stay square
    label: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", canonical_method(self.method))
        if not (np.isfinite(self.tile_size) and self.tile_size > 0):
            raise InputError(f"tile size must be a positive number, got {self.tile_size}")
        if self.repeat is not None and not (np.isfinite(self.repeat) and self.repeat > 0):
            raise InputError(f"repeat must be a positive number, got {self.repeat}")
        if not (np.isfinite(self.texel_aspect) and self.texel_aspect > 0):
            raise InputError(f"texel aspect must be a positive number, got {self.texel_aspect}")
        if self.axis not in AXES:
            raise InputError(f"axis must be one of {', '.join(AXES)}, got {self.axis!r}")
        if self.center is not None and (len(self.center) != 3 or not np.all(np.isfinite(self.center))):
            raise InputError(f"center must be three finite numbers, got {self.center}")
        if self.uv_space not in ("tiles", "atlas"):
            raise InputError(f"uv space must be 'tiles' or 'atlas', got {self.uv_space!r}")
        if self.uv_space == "atlas" and self.method not in ("xatlas", AUTO):
            raise InputError("uv space 'atlas' needs --method xatlas")
        around = ("spherical", "cylindrical", AUTO)  # the methods with an axis and a centre
        for name, value, unset in (("repeat", self.repeat, None), ("axis", self.axis, "auto"), ("center", self.center, None)):
            if value != unset and self.method not in around:
                raise InputError(f"{name} applies to --method spherical or cylindrical, not {self.method}")
        if self.caps and self.method not in ("cylindrical", AUTO):
            raise InputError("caps apply to --method cylindrical only")
        if self.xatlas is not None and self.method not in ("xatlas", AUTO):
            raise InputError("xatlas options given for a method other than xatlas")

    def as_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("label", "xatlas")}
        if self.xatlas is not None:
            out["xatlas"] = {f.name: getattr(self.xatlas, f.name) for f in fields(self.xatlas)}
        return out


def project(mesh: Mesh, options: UnwrapOptions | None = None, **kw: Any) -> UVLayout:
    """The UVLayout of ``mesh`` for ``options.method`` (keywords build UnwrapOptions).

    An analytic projection sees the mesh welded by position (the file's UV seams are gone);
    ``stats["seam_vertices"]`` follows the one definition of seam_vertex_count.
    """
    opts = options or UnwrapOptions(**kw)
    check_unwrappable(mesh)
    if opts.method == AS_IS:
        layout = _as_is(mesh)
    elif opts.method == AUTO:
        layout = _auto(mesh, opts)
    else:
        if opts.method == "xatlas":  # xatlas welds colocal vertices itself, may read normals/UVs
            layout = _project(mesh, opts)
        else:
            welded, ids = weld_for_projection(mesh)
            layout = _project(welded, opts)
            if ids is not None:  # some vertices shared a position: back onto the caller's vertices
                layout = _unweld(mesh, layout)
        if opts.texel_aspect != 1.0 and opts.uv_space == "tiles":
            layout = _square_texels(layout, opts.texel_aspect)
    from texprep.geometry.layout import as_written
    from texprep.metrics.charts import seam_vertex_count

    pos, uv = as_written(mesh.positions[layout.vmapping], layout.uv)
    stats = {**layout.stats, "seam_vertices": seam_vertex_count(pos, uv, layout.indices)}
    return UVLayout(layout.uv, layout.indices, layout.vmapping, layout.method, layout.chart_ids, stats)


def weld_for_projection(mesh: Mesh) -> tuple[Mesh, np.ndarray | None]:
    """The mesh with bit-equal positions merged (UVs, tangents and normals dropped).

    Returns ``(welded, ids)``: ``ids[i]`` is the welded vertex of mesh vertex i; None when no
    two vertices share a position (then ``welded`` has the same vertices).
    """
    from texprep.metrics.charts import weld_positions

    ids = weld_positions(mesh.positions)
    n = int(ids.max()) + 1 if len(ids) else 0
    if n == mesh.n_vertices:
        return Mesh(mesh.positions, mesh.indices, name=mesh.name), None
    first = np.full(n, mesh.n_vertices, np.int64)
    np.minimum.at(first, ids, np.arange(mesh.n_vertices))
    order = np.argsort(first, kind="stable")  # welded vertices keep the source order
    new_id = np.empty(n, np.int64)
    new_id[order] = np.arange(n)
    ids = new_id[ids]
    return Mesh(mesh.positions[first[order]], ids[mesh.indices], name=mesh.name), ids


def _unweld(mesh: Mesh, layout: UVLayout) -> UVLayout:
    """A layout of the welded mesh back on ``mesh``'s vertices.

    One output vertex per (layout vertex, position + normal of the source vertex): the file's
    UV splits vanish, its hard normal edges stay.
    """
    from texprep.metrics.charts import _bits, group_ids

    cols = _bits(mesh.positions).T if mesh.normals is None else np.hstack([_bits(mesh.positions), _bits(mesh.normals)]).T
    normal_id, n_normal = group_ids(*(np.ascontiguousarray(c) for c in cols))
    corner_src = mesh.indices.ravel()
    corner_lay = layout.indices.ravel()
    key = corner_lay * n_normal + normal_id[corner_src]
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    uv = layout.uv[corner_lay[first]]
    vmapping = corner_src[first]
    stats = {**layout.stats, "n_split_vertices": int(len(uv) - len(np.unique(corner_src))),
             "n_source_vertices": mesh.n_vertices}
    return UVLayout(uv, inverse.reshape(-1, 3), vmapping, layout.method, layout.chart_ids, stats)


def _as_is(mesh: Mesh) -> UVLayout:
    """The file's own UVs as a layout: one layout vertex per mesh vertex."""
    if mesh.uvs is None:
        raise InputError("model has no UVs, so there is nothing to keep as-is; pick a projection", mesh.name)
    if not np.isfinite(mesh.uvs).all():
        raise InputError("model has NaN or infinite UVs", mesh.name)
    n = mesh.n_vertices
    stats = {"n_source_vertices": n, "n_split_vertices": 0}
    return UVLayout(mesh.uvs, mesh.indices, np.arange(n), AS_IS, np.zeros(mesh.n_faces, np.int64), stats)


def _square_texels(layout: UVLayout, aspect: float) -> UVLayout:
    """A W x H tile spans tile_size in u and tile_size * H / W in v: scale v by W / H."""
    uv = layout.uv * np.array([1.0, aspect])
    stats = {**layout.stats, "texel_aspect": aspect}
    return UVLayout(uv, layout.indices, layout.vmapping, layout.method, layout.chart_ids, stats)


def _project(mesh: Mesh, opts: UnwrapOptions) -> UVLayout:
    from texprep.geometry import projection

    common = {"tile_size": opts.tile_size, "repeat": opts.repeat}
    if opts.method == "spherical":
        return projection.spherical(mesh, center=opts.center, axis=opts.axis, **common)
    if opts.method == "cylindrical":
        return projection.cylindrical(mesh, center=opts.center, axis=opts.axis, caps=opts.caps, **common)
    if opts.method == "box":
        return projection.box(mesh, tile_size=opts.tile_size)
    from texprep.geometry.xatlas_unwrap import xatlas_layout

    return xatlas_layout(
        mesh,
        options=opts.xatlas,
        tile_size=opts.tile_size,
        uv_space=opts.uv_space,
        isolate=opts.isolate,
        timeout=opts.timeout,
        label=opts.label or mesh.name,
    )


def _auto(mesh: Mesh, opts: UnwrapOptions) -> UVLayout:
    """The layout of the method with the lowest L2 stretch; its stats say what was compared."""
    from dataclasses import replace

    from texprep.report.best import best_projection

    def for_method(m: str) -> UnwrapOptions:
        around = m in ("spherical", "cylindrical")
        return replace(opts, method=m, caps=opts.caps and m == "cylindrical",
                       xatlas=opts.xatlas if m == "xatlas" else None,
                       uv_space=opts.uv_space if m == "xatlas" else "tiles",
                       repeat=opts.repeat if around else None, axis=opts.axis if around else "auto",
                       center=opts.center if around else None)

    per_method = {m: for_method(m) for m in METHODS}
    best = best_projection(mesh, METHODS, "L2", tile_size=opts.tile_size, options=per_method)
    layout = best.layout
    stats = {**layout.stats, "auto": {"chosen": best.method, "metric": "l2_stretch",
             "values": {m: r["l2_stretch"] for m, r in best.results.items()}, "errors": dict(best.errors)}}
    return UVLayout(layout.uv, layout.indices, layout.vmapping, layout.method, layout.chart_ids, stats)


def unwrap(mesh: Mesh | Asset, method: str = "spherical", *, options: UnwrapOptions | None = None, **kw: Any) -> Asset:
    """Project, split at the seams and (by default) add MikkTSpace tangents; returns a new Asset."""
    asset = mesh if isinstance(mesh, Asset) else Asset(mesh=mesh)
    opts = options or UnwrapOptions(method=method, **kw)
    source = asset.mesh
    layout = project(source, opts)
    from texprep.geometry.layout import apply_layout

    out = apply_layout(source, layout)
    source_vertex = layout.vmapping
    if opts.tangents:
        from texprep.geometry.tangents import compute_tangents_with_map

        out, tmap = compute_tangents_with_map(out)
        source_vertex = source_vertex[tmap]
    source_vertex = np.asarray(source_vertex).copy()
    source_vertex.setflags(write=False)
    meta = {
        "method": layout.method,
        "requested_method": opts.method,
        "options": opts.as_dict(),
        "uv_stats": dict(layout.stats),
        "source_vertices": source.n_vertices,
        "source_vertex": source_vertex,
        "seam_vertices": int(layout.stats["seam_vertices"]),  # one definition: seam_vertex_count
    }
    return asset.replace(mesh=out, uv_layout=layout, meta=meta)


def unwrap_stage(method: str = "spherical", **kw: Any):
    """Pipeline stage factory: options are checked now, the unwrap runs when the stage is called."""
    from texprep.pipeline import Stage

    opts = UnwrapOptions(method=method, **kw)
    return Stage(f"uv.{opts.method}", opts.as_dict(), lambda asset: unwrap(asset, options=opts))
