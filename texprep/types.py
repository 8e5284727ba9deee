"""Core data model: frozen dataclasses whose numpy arrays are read-only, and the Asset's records.

Conventions (all stages rely on them):
- positions float64 (N, 3); indices int64 (F, 3), counter-clockwise front faces.
- ``Mesh.uvs`` are in the OBJ/OpenGL convention (origin bottom-left, v up), in *tiles* of a
  tiling texture (values outside [0, 1] are fine). glTF gather writes (u, 1 - v).
- tangents float64 (N, 4), w = +-1, already in glTF's convention (see geometry/tangents.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from texprep.render.materials import Part


def _is_frozen(value: Any, dtype: Any) -> bool:
    """True for a C-contiguous read-only array whose memory nobody can write through."""
    if not isinstance(value, np.ndarray) or value.dtype != np.dtype(dtype) or value.flags.writeable:
        return False
    base = value.base
    while isinstance(base, np.ndarray):
        if base.flags.writeable:
            return False
        base = base.base
    return base is None and value.flags.c_contiguous


def frozen_array(value: Any, dtype: Any, shape: tuple[int | None, ...], name: str) -> np.ndarray:
    """Return a read-only contiguous copy of ``value`` checked against ``shape`` (None = any)."""
    if _is_frozen(value, dtype):
        arr = value  # already immutable all the way down: sharing it is safe and saves a copy
        if arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape, strict=False)):
            return arr
    arr = np.ascontiguousarray(value, dtype=dtype)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape, strict=False)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if arr is value or np.shares_memory(arr, np.asarray(value)):
        arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _opt(value: Any, dtype: Any, shape: tuple[int | None, ...], name: str) -> np.ndarray | None:
    return None if value is None else frozen_array(value, dtype, shape, name)


def _freeze_mapping(m: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return MappingProxyType(dict(m or {}))


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh with optional per-vertex attributes (one index buffer for all)."""

    positions: np.ndarray
    indices: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    tangents: np.ndarray | None = None
    name: str = "mesh"
    uvs1: np.ndarray | None = None  # a second UV set (glTF TEXCOORD_1), e.g. a bake atlas
    # source_vertex[i]: the welded source vertex output vertex i copies (seam and tangent splits)
    source_vertex: np.ndarray | None = None

    def __post_init__(self) -> None:
        pos = frozen_array(self.positions, np.float64, (None, 3), "positions")
        idx = frozen_array(self.indices, np.int64, (None, 3), "indices")
        n = len(pos)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "indices", idx)
        object.__setattr__(self, "normals", _opt(self.normals, np.float64, (n, 3), "normals"))
        object.__setattr__(self, "uvs", _opt(self.uvs, np.float64, (n, 2), "uvs"))
        object.__setattr__(self, "tangents", _opt(self.tangents, np.float64, (n, 4), "tangents"))
        object.__setattr__(self, "uvs1", _opt(self.uvs1, np.float64, (n, 2), "uvs1"))
        object.__setattr__(self, "source_vertex", _opt(self.source_vertex, np.int64, (n,), "source_vertex"))
        if self.uvs1 is not None and self.uvs is None:
            raise ValueError("uvs1 (TEXCOORD_1) needs uvs (set 0) as well")
        if self.source_vertex is not None and len(self.source_vertex) and self.source_vertex.min() < 0:
            raise ValueError("source_vertex must be >= 0")
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ValueError(f"indices must lie in [0, {n}), got [{idx.min()}, {idx.max()}]")

    @property
    def n_vertices(self) -> int:
        return len(self.positions)

    @property
    def n_faces(self) -> int:
        return len(self.indices)

    @property
    def uv_sets(self) -> tuple[np.ndarray, ...]:
        """The UV sets in TEXCOORD order: ``uvs`` (set 0, tiling) then ``uvs1`` (set 1, atlas)."""
        sets = [] if self.uvs is None else [self.uvs]
        if self.uvs1 is not None:
            sets.append(self.uvs1)
        return tuple(sets)

    def replace(self, **changes: Any) -> Mesh:
        return replace(self, **changes)


@dataclass(frozen=True, eq=False)
class UVLayout:
    """A UV parameterisation: its own vertices (split at seams) mapped back to source vertices.

    ``uv[i]`` belongs to output vertex i, which copies source vertex ``vmapping[i]``;
    ``indices`` index output vertices; ``chart_ids`` gives each face's chart.
    """

    uv: np.ndarray
    indices: np.ndarray
    vmapping: np.ndarray
    method: str
    chart_ids: np.ndarray
    stats: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        uv = frozen_array(self.uv, np.float64, (None, 2), "uv")
        idx = frozen_array(self.indices, np.int64, (None, 3), "indices")
        vm = frozen_array(self.vmapping, np.int64, (len(uv),), "vmapping")
        ch = frozen_array(self.chart_ids, np.int64, (len(idx),), "chart_ids")
        for k, v in (("uv", uv), ("indices", idx), ("vmapping", vm), ("chart_ids", ch)):
            object.__setattr__(self, k, v)
        object.__setattr__(self, "stats", _freeze_mapping(self.stats))
        if idx.size and (idx.min() < 0 or idx.max() >= len(uv)):
            raise ValueError("UVLayout indices out of range")

    @property
    def n_charts(self) -> int:
        return int(len(np.unique(self.chart_ids))) if len(self.chart_ids) else 0


@dataclass(frozen=True)
class TextureMap:
    """One map of a material: a file on disk (or in memory) with what it means."""

    role: str  # albedo, normal, roughness, metalness, ao, arm, displacement, ...
    path: Path | None
    width: int
    height: int
    channels: int
    bit_depth: int  # 8, 16 or 32 (float)
    colorspace: str  # "srgb" or "linear"
    source: str | None = None  # original file name (or "zip:member")
    sha256: str | None = None
    normal_convention: str | None = None  # "gl" for normal maps after ingest
    pixels: np.ndarray | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class MaterialPack:
    """A set of maps for one material plus its manifest (material.json contents)."""

    name: str
    maps: Mapping[str, TextureMap]
    resolution: tuple[int, int]
    tile_size_m: float | None = None
    manifest: Mapping[str, Any] = field(default_factory=dict)
    root: Path | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "maps", _freeze_mapping(self.maps))
        object.__setattr__(self, "manifest", _freeze_mapping(self.manifest))

    def get(self, role: str) -> TextureMap | None:
        return self.maps.get(role)


# --- what the stages record about an Asset: one small frozen record per concern --------------


@dataclass(frozen=True)
class Source:
    """Where the mesh came from: ``model`` a file path or sample name, ``label`` the job's name for
    it (errors and xatlas's NativeCrash name it); both None for a mesh built in memory."""

    model: str | None = None
    label: str | None = None


@dataclass(frozen=True)
class UVInfo:
    """One UV set as its uv stage made it: the method that ran (``requested_method`` may be auto),
    the stage's options as given (None fields came from the material), the layout's stats."""

    method: str
    requested_method: str
    options: Any
    stats: Mapping[str, Any]
    seam_vertices: int
    texel_aspect: float = 1.0  # texture width / height the UVs keep texels square for
    source_vertices: int = 0  # welded source vertices the new ones map back onto


@dataclass(frozen=True)
class BakeInfo:
    """What subdivide, displace and bake.ao did (None: the stage did not run, or had no map)."""

    subdivide: Mapping[str, Any] | None = None
    displacement: Mapping[str, Any] | None = None
    error: Mapping[str, Any] | None = None  # the bake error (texprep.geometry.displace)
    ao: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class Outputs:
    """The files the stages wrote, in order; ``glb`` the last .glb, with its export's figures."""

    files: tuple[str, ...] = ()
    glb: str | None = None
    quantization: Mapping[str, Any] | None = None  # export.glb with quantize
    web: Mapping[str, Any] | None = None  # export.web (texprep.web.run.optimize's stats)
    transfer: Mapping[str, Any] | None = None  # bake.transfer's summary

    def wrote(self, path: str | Path, **changes: Any) -> Outputs:
        """These outputs plus ``path`` (``glb=True``: it is the glb now) and the given figures."""
        if changes.pop("glb", False):
            changes["glb"] = str(path)
        return replace(self, files=(*self.files, str(path)), **changes)


@dataclass(frozen=True)
class Metrics:
    """``uv``: the metrics stage's distortion of UV set 0; ``screen``: render's, per view."""

    uv: Mapping[str, Any] | None = None
    screen: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class RenderInfo:
    """What a render stage drew with: the environment's name (None: no pbr frame) and the GL renderer."""

    environment: str | None
    renderer: str


@dataclass(frozen=True, eq=False)
class Asset:
    """What flows through a pipeline: a mesh, an optional material and the stages' records."""

    mesh: Mesh
    material: MaterialPack | None = None
    uv_layout: UVLayout | None = None
    source: Source = Source()
    uv: UVInfo | None = None  # UV set 0
    uv1: UVInfo | None = None  # UV set 1
    bake: BakeInfo = BakeInfo()
    outputs: Outputs = Outputs()
    metrics: Metrics = Metrics()
    render: RenderInfo | None = None  # the last render stage's
    notes: tuple[str, ...] = ()  # warnings and notes for the job's summary line
    parts: tuple[Part, ...] = ()  # a multi-material glTF's primitives, as the renderer draws them

    @property
    def texel_aspect(self) -> float:
        """UV set 0's texel aspect (1.0 before a uv stage)."""
        return self.uv.texel_aspect if self.uv is not None else 1.0

    def replace(self, **changes: Any) -> Asset:
        return replace(self, **changes)
