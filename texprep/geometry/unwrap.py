"""Project: one entry point over every UV projection; returns the bare UVLayout.

Splitting the mesh along the layout is texprep.geometry.layout.apply_layout; tangents are their
own stage (texprep.stages.tangents); choosing a method by measuring them ("auto") is selection,
above geometry (texprep.select). The whole unwrap runs as a stage list (texprep.unwrap_job.unwrap).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from texprep.errors import InputError
from texprep.geometry.validate import check_unwrappable  # one rule for every method
from texprep.types import Mesh, UVLayout

if TYPE_CHECKING:
    from texprep.context import RunContext

# the one method vocabulary of unwrap, report and auto (docs/unwrap.md, "Methods")
METHODS = ("spherical", "cylindrical", "box", "atlas")  # what auto, report and demo compare
CHART_METHODS = ("atlas", "xatlas")  # chart unwraps: "atlas" is texprep's fast one, "xatlas" raw
PROJECTIONS = (*METHODS, "xatlas")  # every method that makes new UVs
AS_IS = "as-is"  # keep the UVs the file already has
AUTO = "auto"  # pick the projection with the lowest L2 stretch (texprep.select, stage uv.auto)
METHOD_CHOICES = (*PROJECTIONS, AS_IS, AUTO)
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
    """What a projection computes, checked before any work; messages name the parameter.

    Run settings (isolation of xatlas, its timeout, the job's label) are not options: they
    come from a texprep.context.RunContext. Tangents are a stage of their own.
    """

    method: str = "spherical"
    tile_size: float = 1.0
    repeat: float | None = None
    center: tuple[float, float, float] | None = None
    axis: str = "auto"
    caps: bool = False
    xatlas: Any = None  # texprep.geometry.xatlas_unwrap.XatlasOptions
    atlas: Any = None  # texprep.geometry.atlas.AtlasOptions
    uv_space: str = "tiles"
    texel_aspect: float = 1.0  # texture width / height: v is scaled by it so texels stay square

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", canonical_method(self.method))
        if not (np.isfinite(self.tile_size) and self.tile_size > 0):
            raise InputError(f"tile_size must be a positive number, got {self.tile_size}")
        if self.repeat is not None and not (np.isfinite(self.repeat) and self.repeat > 0):
            raise InputError(f"repeat must be a positive number, got {self.repeat}")
        if not (np.isfinite(self.texel_aspect) and self.texel_aspect > 0):
            raise InputError(f"texel_aspect must be a positive number, got {self.texel_aspect}")
        if self.axis not in AXES:
            raise InputError(f"axis must be one of {', '.join(AXES)}, got {self.axis!r}")
        if self.center is not None and (len(self.center) != 3 or not np.all(np.isfinite(self.center))):
            raise InputError(f"center must be three finite numbers, got {self.center}")
        if self.uv_space not in ("tiles", "atlas"):
            raise InputError(f"uv_space must be 'tiles' or 'atlas', got {self.uv_space!r}")
        if self.uv_space == "atlas" and self.method not in (*CHART_METHODS, AUTO):
            raise InputError(f"uv_space 'atlas' needs a chart method (atlas or xatlas), not {self.method}")
        around = ("spherical", "cylindrical", AUTO)  # the methods with an axis and a centre
        for name, value, unset in (("repeat", self.repeat, None), ("axis", self.axis, "auto"), ("center", self.center, None)):
            if value != unset and self.method not in around:
                raise InputError(f"{name} applies to the spherical and cylindrical methods only, not {self.method}")
        if self.caps and self.method not in ("cylindrical", AUTO):
            raise InputError(f"caps apply to the cylindrical method only, not {self.method}")
        if self.xatlas is not None and self.method not in ("xatlas", AUTO):
            raise InputError(f"xatlas options apply to the xatlas method only, not {self.method}")
        if self.atlas is not None and self.method not in ("atlas", AUTO):
            raise InputError(f"atlas options apply to the atlas method only, not {self.method}")

    def for_method(self, method: str) -> UnwrapOptions:
        """These options for one candidate ``method`` of auto: options it does not take dropped."""
        from dataclasses import replace

        around = method in ("spherical", "cylindrical")
        return replace(self, method=method, caps=self.caps and method == "cylindrical",
                       xatlas=self.xatlas if method == "xatlas" else None,
                       atlas=self.atlas if method == "atlas" else None,
                       uv_space=self.uv_space if method in CHART_METHODS else "tiles",
                       repeat=self.repeat if around else None, axis=self.axis if around else "auto",
                       center=self.center if around else None)

    def as_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("xatlas", "atlas")}
        for name in ("xatlas", "atlas"):
            value = getattr(self, name)
            if value is not None:
                out[name] = {f.name: getattr(value, f.name) for f in fields(value)}
        return out


ANALYTIC = ("spherical", "cylindrical", "box")  # welded by position here, then projected


def project(mesh: Mesh, options: UnwrapOptions | None = None, *, ctx: RunContext | None = None,
            checked: bool = False, **kw: Any) -> UVLayout:
    """The UVLayout of ``mesh`` for ``options.method`` (keywords build UnwrapOptions).

    ``ctx`` gives the run settings of xatlas (isolation, timeout, label). An analytic projection
    sees the mesh welded by position (the file's UV seams are gone); ``stats["seam_vertices"]``
    follows the one definition of seam_vertex_count. "auto" is selection: texprep.select.
    ``checked``: the caller already ran check_unwrappable on ``mesh`` (the uv stages do).
    """
    opts = options or UnwrapOptions(**kw)
    if not checked:
        check_unwrappable(mesh)
    if opts.method == AUTO:
        raise InputError("method auto measures every projection: use the uv.auto stage or texprep.select.auto_layout")
    points = written_points(mesh.positions)
    all_used = opts.method in ANALYTIC  # their layouts reference every vertex they make
    if opts.method == AS_IS:
        layout = _as_is(mesh)
    else:
        if opts.method in CHART_METHODS:  # both weld colocal vertices themselves
            layout = _project(mesh, opts, ctx)
        elif points[1] == mesh.n_vertices:  # distinct float32 positions: distinct float64 ones
            layout = _project(mesh, opts)
        else:
            welded, ids = weld_for_projection(mesh)
            layout = _project(welded, opts)
            if ids is not None:  # some vertices shared a position: back onto the caller's vertices
                layout = _unweld(mesh, layout)
        if opts.texel_aspect != 1.0 and opts.uv_space == "tiles":
            layout = _square_texels(layout, opts.texel_aspect)
    stats = {**layout.stats, "seam_vertices": seam_vertices(layout, points, all_used)}
    return UVLayout(layout.uv, layout.indices, layout.vmapping, layout.method, layout.chart_ids, stats)


def written_points(positions: np.ndarray) -> tuple[np.ndarray | None, int]:
    """(id per vertex, count) of the distinct positions a .glb stores (float32, -0 as +0).

    The same partition as seam_vertex_count's welding of as_written positions, on two packed
    columns (x and y bits in one word, z in the other) instead of three. Ids None: no two
    vertices share a point, shown by one sort of a 64-bit mix of the three (distinct mixes are
    distinct points; any equal pair, collision or not, takes the grouping).
    """
    from texprep.geometry.rows import all_distinct, group_rows

    p = np.asarray(positions, np.float64).astype(np.float32)
    p += np.float32(0.0)  # -0.0 + 0.0 = +0.0
    w = p.view(np.uint32)
    xy = w[:, 0].astype(np.uint64) << np.uint64(32)
    xy |= w[:, 1]
    z = w[:, 2].astype(np.int64)
    if all_distinct(z, xy):
        return None, len(xy)
    return group_rows(xy.view(np.int64), z)[:2]


def seam_vertices(layout: UVLayout, points: tuple[np.ndarray | None, int], all_used: bool = False) -> int:
    """seam_vertex_count of ``layout`` as written, from ``written_points`` of its source mesh.

    #distinct (position, u, v) - #distinct positions: a vertex alone at its point is one of
    each, so only the vertices sharing a point (seam copies and their originals) are grouped.
    ``all_used``: every layout vertex is referenced (else the unreferenced ones are skipped).
    """
    from texprep.geometry.layout import as_written
    from texprep.geometry.rows import bits, group_rows
    from texprep.metrics.charts import used_vertices

    pid, n_pid = points
    vm, uv = layout.vmapping, layout.uv
    if not all_used:
        used = used_vertices(layout.indices, len(uv))
        if len(used) < len(uv):
            vm, uv = vm[used], uv[used]
    p = vm if pid is None else pid[vm]
    per_point = np.bincount(p, minlength=n_pid)
    shared = np.flatnonzero(per_point[p] > 1)
    n_uv = len(p) - len(shared)
    if len(shared):
        ub = bits(as_written(np.zeros((0, 3)), uv[shared])[1])  # the UVs alone: no positions
        n_uv += group_rows(p[shared], np.ascontiguousarray(ub[:, 0]), np.ascontiguousarray(ub[:, 1])).count
    return int(n_uv - np.count_nonzero(per_point))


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
    from texprep.geometry.rows import bits, group_rows, unique

    cols = bits(mesh.positions).T if mesh.normals is None else np.hstack([bits(mesh.positions), bits(mesh.normals)]).T
    normal_id, n_normal, _ = group_rows(*(np.ascontiguousarray(c) for c in cols))
    corner_src = mesh.indices.ravel()
    corner_lay = layout.indices.ravel()
    key = corner_lay * n_normal + normal_id[corner_src]
    _, first, inverse = unique(key, consume=True, first=True)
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


def _project(mesh: Mesh, opts: UnwrapOptions, ctx: RunContext | None = None) -> UVLayout:
    from texprep.geometry import projection

    common = {"tile_size": opts.tile_size, "repeat": opts.repeat}
    if opts.method == "spherical":
        return projection.spherical(mesh, center=opts.center, axis=opts.axis, **common)
    if opts.method == "cylindrical":
        return projection.cylindrical(mesh, center=opts.center, axis=opts.axis, caps=opts.caps, **common)
    if opts.method == "box":
        return projection.box(mesh, tile_size=opts.tile_size)
    from texprep.context import RunContext

    ctx = ctx or RunContext()
    if opts.method == "atlas":
        from texprep.geometry.atlas import atlas_layout

        return atlas_layout(mesh, options=opts.atlas, tile_size=opts.tile_size, uv_space=opts.uv_space,
                            isolate=ctx.isolate, timeout=ctx.timeout, label=ctx.label or mesh.name)
    from texprep.geometry.xatlas_unwrap import xatlas_layout

    return xatlas_layout(
        mesh,
        options=opts.xatlas,
        tile_size=opts.tile_size,
        uv_space=opts.uv_space,
        isolate=ctx.isolate,
        timeout=ctx.timeout,
        label=ctx.label or mesh.name,
    )
