"""xatlas unwrap in a child process, with UVs corrected to a uniform scale.

``xatlas_layout(mesh)`` (alias ``xatlas``) returns a :class:`UVLayout` whose UVs are, by
default, in *tiles*: one tile covers ``tile_size`` world units on every chart. With
``uv_space="atlas"`` they are xatlas's packed atlas normalised by ``max(width, height)``
(square-corrected, in [0, 1]) for baking. See docs/xatlas.md for the formulas.
"""

from __future__ import annotations

import math
import numbers
from collections import Counter
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from texprep.errors import InputError, TexprepError
from texprep.geometry.validate import face_areas
from texprep.types import Mesh, UVLayout

METHOD = "xatlas"
MAX_ATLAS_SIDE = 16384  # texels; beyond this xatlas's packing bitmaps eat memory for hours
_NO_CHART = 0xFFFFFFFF  # xatlas's chart/atlas index for faces it ignored (zero area)
_CHART_FIELDS = (
    "max_chart_area", "max_boundary_length", "normal_deviation_weight", "roundness_weight",
    "straightness_weight", "normal_seam_weight", "texture_seam_weight", "max_cost",
    "max_iterations", "use_input_mesh_uvs", "fix_winding",
)  # fmt: skip
_PACK_NAMES = {"block_align": "blockAlign", "brute_force": "bruteForce"}  # ours -> xatlas's


@dataclass(frozen=True)
class XatlasOptions:
    """xatlas ChartOptions and PackOptions (defaults are xatlas 0.0.11's), checked up front."""

    # ChartOptions: how faces are grown into charts
    max_chart_area: float = 0.0  # world units^2, 0 = no limit
    max_boundary_length: float = 0.0  # world units, 0 = no limit
    normal_deviation_weight: float = 2.0
    roundness_weight: float = 0.01
    straightness_weight: float = 6.0
    normal_seam_weight: float = 4.0  # > 1000 means normal seams are never crossed
    texture_seam_weight: float = 0.5
    max_cost: float = 2.0  # a chart stops growing when the cost of a face exceeds this
    max_iterations: int = 1
    use_input_mesh_uvs: bool = False
    fix_winding: bool = False
    # PackOptions: how charts are laid out in the atlas
    resolution: int = 0  # atlas side in texels; 0 = one atlas sized by texels_per_unit
    padding: int = 0  # texels between charts
    texels_per_unit: float = 0.0  # 0 = xatlas estimates one (about 1024^2 texels in all)
    bilinear: bool = True
    block_align: bool = False
    brute_force: bool = False
    rotate_charts: bool = True
    rotate_charts_to_axis: bool = True
    max_chart_size: int = 0  # texels, 0 = no limit

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _checked(f.name, f.type, getattr(self, f.name)))
        if self.max_cost <= 0:
            raise InputError(f"xatlas option max_cost must be > 0, got {self.max_cost!r}")
        if self.max_iterations < 1:
            raise InputError(
                f"xatlas option max_iterations must be >= 1, got {self.max_iterations!r}"
            )
        for name in ("resolution", "max_chart_size"):
            if getattr(self, name) > MAX_ATLAS_SIDE:
                raise InputError(
                    f"xatlas option {name} must be <= {MAX_ATLAS_SIDE} texels, got {getattr(self, name)}"
                )

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> XatlasOptions:
        """Build from CLI-style names: dashes or xatlas's camelCase (blockAlign) are accepted."""
        back = {v: k for k, v in _PACK_NAMES.items()}
        names = {f.name for f in fields(cls)}
        clean: dict[str, Any] = {}
        for key, value in kwargs.items():
            name = back.get(key, key.replace("-", "_"))
            if name not in names:
                raise InputError(
                    f"unknown xatlas option {key!r}; known: {', '.join(sorted(names))}"
                )
            clean[name] = value
        return cls(**clean)

    def chart_kwargs(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in _CHART_FIELDS}

    def pack_kwargs(self) -> dict[str, Any]:
        return {
            _PACK_NAMES.get(f.name, f.name): getattr(self, f.name)
            for f in fields(self)
            if f.name not in _CHART_FIELDS
        }


def _checked(name: str, kind: str, value: Any) -> Any:
    """``value`` as a plain bool / int / float (what pybind11 wants), or a clear InputError."""
    if kind == "bool":
        if not isinstance(value, bool | np.bool_):
            raise InputError(f"xatlas option {name} must be true or false, got {value!r}")
        return bool(value)
    whole = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
    if kind == "int" and not whole:
        raise InputError(f"xatlas option {name} must be an integer, got {value!r}")
    if (
        not (whole or isinstance(value, float | np.floating))
        or not math.isfinite(value)
        or value < 0
    ):
        raise InputError(f"xatlas option {name} must be a finite number >= 0, got {value!r}")
    return int(value) if kind == "int" else float(value)


def _run_xatlas(
    positions: np.ndarray,
    indices: np.ndarray,
    normals: np.ndarray | None,
    uvs: np.ndarray | None,
    chart_kw: dict[str, Any],
    pack_kw: dict[str, Any],
) -> dict[str, Any]:
    """The native part (runs in the child): xatlas's raw output plus its chart bookkeeping."""
    import xatlas as xa  # a local name: this module exports a function called xatlas

    atlas = xa.Atlas()
    try:
        atlas.add_mesh(positions=positions, indices=indices, normals=normals, uvs=uvs)
    except RuntimeError as exc:  # AddMeshError: index out of range, invalid face, ...
        raise InputError(f"xatlas rejected the mesh: {exc}") from None
    chart_opts, pack_opts = xa.ChartOptions(), xa.PackOptions()
    for opts, kw in ((chart_opts, chart_kw), (pack_opts, pack_kw)):
        for key, value in kw.items():
            setattr(opts, key, value)
    atlas.generate(chart_options=chart_opts, pack_options=pack_opts)
    vmapping, out_indices, uv = atlas.get_mesh(0)
    vertex_atlas, vertex_chart = atlas.get_mesh_vertex_assignment(0)
    face_chart = np.full(len(out_indices), _NO_CHART, dtype=np.uint32)
    chart_types = []
    for c in range(atlas.get_mesh_chart_count(0)):
        chart = atlas.get_mesh_chart(0, c)
        face_chart[np.asarray(chart.faces, dtype=np.int64)] = c
        chart_types.append(str(chart.type).rsplit(".", 1)[-1])
    return {
        "vmapping": vmapping, "indices": out_indices, "uv": uv,
        "vertex_atlas": vertex_atlas, "vertex_chart": vertex_chart, "face_chart": face_chart,
        "chart_types": chart_types, "width": int(atlas.width), "height": int(atlas.height),
        "atlas_count": int(atlas.atlas_count), "texels_per_unit": float(atlas.texels_per_unit),
        "utilization": [float(atlas.get_utilization(i)) for i in range(atlas.atlas_count)],
    }  # fmt: skip


def _face_areas(points: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Unsigned triangle areas; points are (N, 2) or (N, 3)."""
    if points.shape[1] == 2:
        return np.abs(_signed_uv_areas(points, indices))
    return face_areas(points, indices)


def _signed_uv_areas(uv: np.ndarray, indices: np.ndarray) -> np.ndarray:
    tri = uv[indices]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def _check_input(mesh: Mesh, options: XatlasOptions, tile_size: float, uv_space: str) -> float:
    """Refuse what xatlas would crash on or answer with garbage; return the 3D surface area."""
    if uv_space not in ("tiles", "atlas"):
        raise InputError(f"uv_space must be 'tiles' or 'atlas', got {uv_space!r}")
    if not (isinstance(tile_size, numbers.Real) and math.isfinite(tile_size) and tile_size > 0):
        raise InputError(f"tile_size must be a finite number > 0, got {tile_size!r}")
    if mesh.n_faces == 0:
        raise InputError(f"mesh '{mesh.name}' has no faces to unwrap")
    if not np.isfinite(mesh.positions).all():
        raise InputError(f"mesh '{mesh.name}' has non-finite vertex positions")
    if options.use_input_mesh_uvs and mesh.uvs is None:
        raise InputError(f"use_input_mesh_uvs needs UVs, and mesh '{mesh.name}' has none")
    area = float(_face_areas(mesh.positions, mesh.indices).sum())
    if not area > 0:
        raise InputError(f"mesh '{mesh.name}': every face has zero area, nothing to unwrap")
    side = options.texels_per_unit * math.sqrt(area)  # texels of the charts packed edge to edge
    if side > MAX_ATLAS_SIDE:
        raise InputError(
            f"texels_per_unit {options.texels_per_unit:g} needs about {side:.0f}^2 texels for a "
            f"surface of {area:.4g} units^2 (limit {MAX_ATLAS_SIDE}^2); lower texels_per_unit"
        )
    return area


def _tile_uvs(raw: dict[str, Any], px: np.ndarray, face_area: np.ndarray, tile_size: float):
    """Atlas texels -> tiles, per chart: divide by the chart's own texels per world unit."""
    n_charts = len(raw["chart_types"])
    face_chart = raw["face_chart"].astype(np.int64)
    vertex_chart = raw["vertex_chart"].astype(np.int64)
    indices = raw["indices"].astype(np.int64)
    in_chart = face_chart != _NO_CHART
    px_area = np.bincount(face_chart[in_chart], _face_areas(px, indices)[in_chart], n_charts)
    world_area = np.bincount(face_chart[in_chart], face_area[in_chart], n_charts)
    measured = math.sqrt(px_area.sum() / world_area.sum())
    ok = (px_area > 0) & (world_area > 0)
    chart_tpu = np.full(n_charts, measured)
    chart_tpu[ok] = np.sqrt(px_area[ok] / world_area[ok])
    vertex_tpu = np.where(
        vertex_chart == _NO_CHART, measured, chart_tpu[np.minimum(vertex_chart, n_charts - 1)]
    )
    uv = px / (vertex_tpu[:, None] * tile_size)
    # mirror charts that xatlas laid out clockwise, so a tiling texture never shows mirrored
    signed = np.bincount(face_chart[in_chart], _signed_uv_areas(uv, indices)[in_chart], n_charts)
    flip = np.zeros(n_charts + 1, dtype=bool)
    flip[:n_charts] = signed < 0
    vc = np.where(vertex_chart == _NO_CHART, n_charts, vertex_chart)
    lo, hi = np.full(n_charts + 1, np.inf), np.full(n_charts + 1, -np.inf)
    np.minimum.at(lo, vc, uv[:, 0])
    np.maximum.at(hi, vc, uv[:, 0])
    mirror = flip[vc]
    uv[mirror, 0] = lo[vc[mirror]] + hi[vc[mirror]] - uv[mirror, 0]
    reported = raw["texels_per_unit"]
    rescaled = int(np.sum(ok & (np.abs(chart_tpu / reported - 1) > 0.02))) if reported > 0 else 0
    return uv, {
        "texels_per_unit_measured": measured,
        "mirrored_charts": int(flip.sum()),
        "rescaled_charts": rescaled,
    }


def xatlas_layout(
    mesh: Mesh,
    *,
    options: XatlasOptions | None = None,
    tile_size: float = 1.0,
    uv_space: str = "tiles",
    isolate: bool = True,
    label: str | None = None,
    timeout: float | None = None,
) -> UVLayout:
    """Unwrap ``mesh`` with xatlas (in a child process unless ``isolate=False``).

    ``uv_space="tiles"``: UV = world length / ``tile_size`` on every chart, charts unmirrored,
    overlaps between charts possible (fine for a tiling texture). ``uv_space="atlas"``: xatlas's
    packing, u and v both divided by ``max(width, height)``, for baking. A native crash or
    ``timeout`` raises NativeCrash naming ``label`` (default "xatlas on '<mesh.name>'").
    """
    from texprep.isolate import run_isolated

    options = options or XatlasOptions()
    _check_input(mesh, options, tile_size, uv_space)
    label = label or f"{METHOD} on '{mesh.name}'"
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    centre = 0.5 * (lo + hi)
    scale = _xatlas_scale(float(np.max(hi - lo)))
    chart_kw, pack_kw = options.chart_kwargs(), options.pack_kwargs()
    # options in world units follow the positions into xatlas's units
    chart_kw["max_chart_area"] *= scale * scale
    chart_kw["max_boundary_length"] *= scale
    pack_kw["texels_per_unit"] /= scale
    args = (
        # centred: float32 keeps its precision; scaled: xatlas's absolute epsilons fit the mesh
        ((mesh.positions - centre) * scale).astype(np.float32),
        mesh.indices.astype(np.uint32),
        None
        if mesh.normals is None or not np.isfinite(mesh.normals).all()
        else mesh.normals.astype(np.float32),
        None
        if mesh.uvs is None or not np.isfinite(mesh.uvs).all()
        else mesh.uvs.astype(np.float32),
        chart_kw,
        pack_kw,
    )
    raw = (
        run_isolated(_run_xatlas, *args, label=label, timeout=timeout)
        if isolate
        else _run_xatlas(*args)
    )
    raw["texels_per_unit"] *= scale  # back to texels per world unit
    return _to_layout(mesh, raw, tile_size, uv_space, label, options)


# xatlas works in float32 with absolute epsilons (~1e-7 on areas): it drops every face of a
# mesh a few millimetres across as degenerate, and overflows (then loops for minutes) on one
# 1e12 units across. Meshes outside [1, 2**16] units are scaled by a power of two into it.
_XATLAS_MIN_EXTENT, _XATLAS_MAX_EXTENT = 1.0, 2.0**16


def _xatlas_scale(extent: float) -> float:
    """A power of two taking a bounding-box extent into [1, 2**16] (1.0 if it already is)."""
    if not (math.isfinite(extent) and extent > 0):
        return 1.0
    exp = math.frexp(extent)[1]  # extent = m * 2**exp, 0.5 <= m < 1
    if extent < _XATLAS_MIN_EXTENT:
        return 2.0 ** (1 - exp)  # extent -> [1, 2)
    if extent > _XATLAS_MAX_EXTENT:
        return 2.0 ** (16 - exp)  # extent -> [2**15, 2**16)
    return 1.0


def _to_layout(
    mesh: Mesh,
    raw: dict[str, Any],
    tile_size: float,
    uv_space: str,
    label: str,
    options: XatlasOptions,
) -> UVLayout:
    vmapping = raw["vmapping"].astype(np.int64)
    indices = raw["indices"].astype(np.int64)
    if indices.shape != mesh.indices.shape or not np.array_equal(vmapping[indices], mesh.indices):
        raise TexprepError(
            f"{label}: xatlas returned {len(indices)} faces that do not match the {mesh.n_faces} input faces"
        )
    n_charts = len(raw["chart_types"])
    if n_charts == 0 or raw["width"] == 0 or raw["height"] == 0:
        raise InputError(f"{label}: xatlas made no charts (every face degenerate?)")
    width, height = raw["width"], raw["height"]
    px = raw["uv"].astype(np.float64) * (width, height)  # undo xatlas-python's u/width, v/height
    face_chart = raw["face_chart"].astype(np.int64)
    ignored = face_chart == _NO_CHART
    chart_ids = face_chart.copy()
    chart_ids[ignored] = n_charts + np.arange(
        int(ignored.sum())
    )  # a zero-area face is its own chart
    stats: dict[str, Any] = {
        "uv_space": uv_space, "tile_size": float(tile_size),
        "atlas_width": width, "atlas_height": height, "atlas_count": raw["atlas_count"],
        "texels_per_unit": raw["texels_per_unit"], "n_charts": n_charts,
        "ignored_faces": int(ignored.sum()), "chart_types": dict(Counter(raw["chart_types"])),
        "utilization": float(np.mean(raw["utilization"])) if raw["utilization"] else 0.0,
        "seam_vertices": int(len(vmapping) - len(np.unique(vmapping))),
        "options": asdict(options),
    }  # fmt: skip
    if uv_space == "atlas":
        if raw["atlas_count"] > 1:
            raise InputError(
                f"{label}: the charts need {raw['atlas_count']} atlases of {width}x{height}; "
                "raise resolution or lower texels_per_unit (or use 0 for either)"
            )
        uv = px / max(width, height)
    else:
        uv, extra = _tile_uvs(raw, px, _face_areas(mesh.positions, mesh.indices), tile_size)
        stats.update(extra)
    return UVLayout(
        uv=uv, indices=indices, vmapping=vmapping, method=METHOD, chart_ids=chart_ids, stats=stats
    )


xatlas = xatlas_layout  # the name the issue asks for; xatlas_layout avoids shadowing the package
