"""The ``atlas`` method: fast chart unwrap with xatlas-grade stretch (docs/atlas.md).

Charts are grown from many small, nearly flat seeds (texprep.geometry.atlas_seeds), flattened
by one block LSCM solve, then merged pairwise while every union keeps its L2 and L-infinity
stretch under the bounds (texprep.geometry.atlas_merge). In ``uv_space="tiles"`` (the default)
one UV unit is ``tile_size`` world units on every chart; ``"atlas"`` packs the charts into
[0, 1] with xatlas's packer (in a child process: native code).

    layout = atlas_layout(mesh)                                   # tiles, 1 tile = 1 unit
    layout = atlas_layout(mesh, uv_space="atlas", options=AtlasOptions(resolution=2048))
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from texprep.errors import InputError, TexprepError
from texprep.types import Mesh, UVLayout

METHOD = "atlas"
DEFAULT_CHART_TEXELS = 1024.0  # sqrt of the texels the charts cover when no size is asked for


@dataclass(frozen=True)
class AtlasOptions:
    """Chart bounds (per chart, with the chart scaled to its 3D area) and packing options."""

    max_l2: float = 1.008  # Sander L2 stretch a chart may reach
    max_linf: float = 1.45  # largest stretch of one texel onto the surface
    min_fill: float = 0.86  # a merged chart fills this much of its moment rectangle (packs well)
    max_angle: float = 40.0  # degrees a seed region's faces may leave its mean normal
    faces_per_seed: float = 48.0  # size of the initial regions, in faces
    # packing (uv_space="atlas"), passed to xatlas's PackOptions
    resolution: int = 0  # atlas side in texels; 0 = sized by texels_per_unit
    padding: int = 2  # texels between charts
    texels_per_unit: float = 0.0  # 0 = about 1024^2 texels of charts (resolution 0) or automatic
    rotate_charts: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "bool":
                if not isinstance(value, bool | np.bool_):
                    raise InputError(f"atlas option {f.name} must be true or false, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
                raise InputError(f"atlas option {f.name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0:
                raise InputError(f"atlas option {f.name} must be a finite number >= 0, got {value!r}")
            if f.type == "int" and int(value) != value:
                raise InputError(f"atlas option {f.name} must be an integer, got {value!r}")
        if self.max_l2 < 1.0 or self.max_linf < 1.0:
            raise InputError("atlas options max_l2 and max_linf must be >= 1 (1 = no stretch)")
        if not 0 < self.max_angle < 90:
            raise InputError(f"atlas option max_angle must be between 0 and 90 degrees, got {self.max_angle!r}")
        if self.min_fill > 1.2:
            raise InputError(f"atlas option min_fill must be between 0 and 1.2, got {self.min_fill!r}")
        if self.faces_per_seed < 1:
            raise InputError(f"atlas option faces_per_seed must be >= 1, got {self.faces_per_seed!r}")
        if self.resolution > 16384:
            raise InputError(f"atlas option resolution must be <= 16384 texels, got {self.resolution}")

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> AtlasOptions:
        names = {f.name for f in fields(cls)}
        clean = {}
        for key, value in kwargs.items():
            name = key.replace("-", "_")
            if name not in names:
                raise InputError(f"unknown atlas option {key!r}; known: {', '.join(sorted(names))}")
            clean[name] = value
        return cls(**clean)


def atlas_layout(
    mesh: Mesh,
    *,
    options: AtlasOptions | None = None,
    tile_size: float = 1.0,
    uv_space: str = "tiles",
    isolate: bool = True,
    label: str | None = None,
    timeout: float | None = None,
) -> UVLayout:
    """Chart UVs of ``mesh``; ``stats`` holds the charts' count and stretch bounds.

    Output vertex i copies source vertex ``vmapping[i]``: vertices are split where charts meet
    and nowhere else. ``isolate``/``timeout`` apply to the native packing of ``"atlas"``.
    """
    options = options or AtlasOptions()
    if uv_space not in ("tiles", "atlas"):
        raise InputError(f"uv_space must be 'tiles' or 'atlas', got {uv_space!r}")
    if not (isinstance(tile_size, int | float) and math.isfinite(tile_size) and tile_size > 0):
        raise InputError(f"tile_size must be a finite number > 0, got {tile_size!r}")
    if mesh.n_faces == 0:
        raise InputError(f"mesh '{mesh.name}' has no faces to unwrap")
    label = label or f"{METHOD} on '{mesh.name}'"
    if uv_space == "atlas" and options.texels_per_unit:
        _check_atlas_side(mesh, options.texels_per_unit)  # before the work, not as a packer crash
    if uv_space == "atlas" and isolate:
        from texprep.isolate import Child

        # the packer's child starts now: its interpreter and imports overlap the charting
        with Child(PACK_MODULE, timeout=timeout) as child:
            return _charts(mesh, options, tile_size, uv_space, child, label)
    return _charts(mesh, options, tile_size, uv_space, None, label)


PACK_MODULE = "texprep.geometry.atlas_pack"


def _charts(mesh: Mesh, options: AtlasOptions, tile_size: float, uv_space: str, child, label: str) -> UVLayout:
    """atlas_layout's work; ``child`` (a started texprep.isolate.Child) packs, None: in process."""
    from texprep.geometry.atlas_merge import merge_charts, normalise
    from texprep.geometry.atlas_mesh import ChartMesh
    from texprep.geometry.atlas_seeds import initial_charts
    from texprep.geometry.atlas_smooth import smooth_borders

    positions = mesh.positions
    centre = 0.5 * (positions.min(axis=0) + positions.max(axis=0))
    cm = ChartMesh(positions - centre, mesh.indices)  # centred: the solves keep their digits
    if not cm.good.any():
        raise InputError(f"mesh '{mesh.name}': every face has zero area, nothing to unwrap")
    chart, cuv = initial_charts(
        cm, faces_per_seed=options.faces_per_seed, max_angle=options.max_angle,
        max_l2=options.max_l2, max_linf=options.max_linf,
    )  # fmt: skip
    n_seed = int(chart.max()) + 1
    chart, cuv = merge_charts(cm, chart, cuv, max_l2=options.max_l2, max_linf=options.max_linf,
                              min_fill=options.min_fill)
    chart, cuv, fs = smooth_borders(cm, chart, cuv, max_l2=options.max_l2, max_linf=options.max_linf)
    chart = np.unique(chart, return_inverse=True)[1] - (1 if (chart < 0).any() else 0)
    cuv = normalise(cm, chart, cuv, fs)
    n_charts = int(chart.max()) + 1
    unused = chart < 0  # zero-area faces: a chart each, all corners at the origin
    chart = np.where(unused, n_charts + np.cumsum(unused) - 1, chart)
    cuv[unused] = 0.0
    layout = _split(mesh, chart, cuv, tile_size)
    stats: dict[str, Any] = {
        "uv_space": uv_space, "tile_size": float(tile_size), "n_charts": n_charts,
        "seed_charts": n_seed, "ignored_faces": int(unused.sum()), "options": asdict(options),
    }  # fmt: skip
    if uv_space == "atlas":
        layout, packed = _pack(layout, options, tile_size, child, label)
        stats.update(packed)
    return UVLayout(layout.uv, layout.indices, layout.vmapping, METHOD, layout.chart_ids,
                    {**layout.stats, **stats})


def _check_atlas_side(mesh: Mesh, texels_per_unit: float) -> None:
    """The charts packed edge to edge must fit xatlas's largest atlas (its bitmaps, else a crash)."""
    from texprep.geometry.validate import face_areas
    from texprep.geometry.xatlas_unwrap import MAX_ATLAS_SIDE

    area = float(face_areas(mesh.positions, mesh.indices).sum())
    side = texels_per_unit * math.sqrt(area)
    if side > MAX_ATLAS_SIDE:
        raise InputError(
            f"texels_per_unit {texels_per_unit:g} needs about {side:.0f}^2 texels for a surface of "
            f"{area:.4g} units^2 (limit {MAX_ATLAS_SIDE}^2); lower texels_per_unit"
        )


def _split(mesh: Mesh, chart: np.ndarray, cuv: np.ndarray, tile_size: float) -> UVLayout:
    """One output vertex per (chart, source vertex, UV) of the corners."""
    from texprep.geometry.rows import bits, group_rows

    src = mesh.indices.reshape(-1)
    flat = cuv.reshape(-1, 2)
    uv_bits = bits(flat)
    corner_chart = np.repeat(chart, 3)
    ids, n, _ = group_rows(corner_chart, src, uv_bits[:, 0], uv_bits[:, 1])
    first = np.full(n, len(src), dtype=np.int64)
    np.minimum.at(first, ids, np.arange(len(src)))
    order = np.argsort(first)  # output vertices in order of first use (first corners are distinct)
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    corners = first[order]
    return UVLayout(flat[corners] / tile_size, rank[ids].reshape(-1, 3), src[corners], METHOD, chart)


def _exact_placement(ours: np.ndarray, packed: np.ndarray, indices: np.ndarray, chart: np.ndarray) -> np.ndarray:
    """Our float64 charts moved where the packer put them (its float32 UVs bend slivers).

    Per chart, the least-squares similarity w = a z + t, or w = a conj(z) + t where the packer
    transposed the chart (complex a: rotation and the one scale), applied to our UVs z.
    """
    n_charts = int(chart.max()) + 1
    vchart = np.zeros(len(ours), dtype=np.int64)
    vchart[indices.ravel()] = np.repeat(chart, 3)
    z = ours[:, 0] + 1j * ours[:, 1]
    w = packed[:, 0] + 1j * packed[:, 1]
    cnt = np.maximum(np.bincount(vchart, minlength=n_charts), 1)

    def mean(x):
        return (np.bincount(vchart, x.real, n_charts) + 1j * np.bincount(vchart, x.imag, n_charts)) / cnt

    zm, wm = mean(z), mean(w)
    zc, wc = z - zm[vchart], w - wm[vchart]
    den = np.maximum(np.bincount(vchart, np.abs(zc) ** 2, n_charts), 1e-300)
    fits = []
    for zz in (zc, np.conj(zc)):  # the packer may also transpose a chart (a mirror)
        a = mean(np.conj(zz) * wc) * cnt / den
        fit = a[vchart] * zz
        fits.append((fit + wm[vchart], np.bincount(vchart, np.abs(fit - wc) ** 2, n_charts)))
    (same, same_res), (mirror, mirror_res) = fits
    out = np.where((mirror_res < same_res)[vchart], mirror, same)
    return np.stack([out.real, out.imag], 1)


def _pack(layout: UVLayout, options: AtlasOptions, tile_size: float, child, label: str):
    from texprep.geometry.atlas_pack import pack_child

    ext = float(np.ptp(layout.uv, axis=0).max()) or 1.0
    scale = 1024.0 / ext  # float32 keeps the charts' digits; texels_per_unit follows the scale
    world = scale / tile_size  # packed units per world unit
    tpu = float(options.texels_per_unit) / world if options.texels_per_unit else 0.0
    if not tpu and not options.resolution:  # a fixed texel budget: the packer's grid, so its fill, does not follow the mesh
        tri = layout.uv[layout.indices] * scale
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        area = 0.5 * float(np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum())
        tpu = DEFAULT_CHART_TEXELS / math.sqrt(area) if area > 0 else 0.0
    pack_kw = {
        "resolution": int(options.resolution), "padding": int(options.padding),
        "texels_per_unit": tpu,
        "rotate_charts": bool(options.rotate_charts), "bilinear": True,
    }  # fmt: skip
    args = (layout.uv * scale, layout.indices, layout.chart_ids, pack_kw)
    raw = child.call(pack_child, *args, label=label) if child is not None else pack_child(*args)
    if raw["atlas_count"] != 1:
        raise InputError(
            f"{label}: the charts need {raw['atlas_count']} atlases of {raw['width']}x{raw['height']}; "
            "raise resolution or lower texels_per_unit (or use 0 for either)"
        )
    vm = raw["vmapping"].astype(np.int64)
    indices = raw["indices"].astype(np.int64)
    if indices.shape != layout.indices.shape or not np.array_equal(vm[indices], layout.indices):
        raise TexprepError(f"{label}: xatlas's packing returned faces that do not match its input")
    side = max(raw["width"], raw["height"])
    uv = raw["uv"].astype(np.float64) * (raw["width"], raw["height"]) / side
    uv = _exact_placement(layout.uv[vm], uv, indices, layout.chart_ids)
    packed = {
        "atlas_width": raw["width"], "atlas_height": raw["height"],
        "texels_per_unit": raw["texels_per_unit"] * world,
        "utilization": float(np.mean(raw["utilization"])) if raw["utilization"] else 0.0,
    }  # fmt: skip
    out = UVLayout(uv, indices, layout.vmapping[vm], METHOD, layout.chart_ids, layout.stats)
    return out, packed
