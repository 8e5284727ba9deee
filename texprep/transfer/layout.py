"""New UVs for a transfer: one chart layout packed into [0, 1] at the atlas size, and the new
mesh that carries both the new UVs (with new MikkTSpace tangents) and, per vertex, the old
attributes (old UVs and old tangent frame) the baker interpolates.

A vertex of the new mesh is one (new layout vertex, old vertex) pair met at a corner, so every
corner keeps its old UV and old tangent exactly whatever seams either layout has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from texprep.errors import InputError
from texprep.transfer.source import Source
from texprep.types import Mesh

METHODS = ("atlas", "xatlas", "box", "cylindrical", "spherical")
MIN_SIZE, EXPECTED_FILL = 64, 0.7
OVERLAP_WARN = 0.005  # packed charts touch at texel edges: a few texels count twice without overlapping  # smallest atlas; the packers' typical chart fill (docs/transfer.md)


@dataclass(frozen=True, eq=False)
class Baked:
    """The new mesh (new UVs in ``mesh.uvs``, new tangents) and the old attributes per vertex."""

    mesh: Mesh
    old_uv0: np.ndarray  # raw glTF TEXCOORD_0 / _1 of the source, top-left origin
    old_uv1: np.ndarray
    old_tangents: np.ndarray | None
    chart_ids: np.ndarray  # per face
    size: int
    notes: tuple[str, ...] = ()


def face_areas(p: np.ndarray, f: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1)


def uv_areas(uv: np.ndarray, f: np.ndarray) -> np.ndarray:
    e1, e2 = uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def texel_density(area3d: np.ndarray, area_uv_texels: np.ndarray) -> np.ndarray:
    """Texels per model unit per face: sqrt(texel area / surface area) (0 where either is 0)."""
    ok = (area3d > 0) & (area_uv_texels > 0)
    out = np.zeros(len(area3d))
    out[ok] = np.sqrt(area_uv_texels[ok] / area3d[ok])
    return out


def source_density(src: Source) -> tuple[np.ndarray, np.ndarray]:
    """(density per face, surface area per face) of the source on its base colour texture (or its
    largest map), faces of untextured materials at density 0."""
    mesh = src.mesh
    a3 = face_areas(mesh.positions, mesh.indices)
    dens = np.zeros(mesh.n_faces)
    for first, count, m in src.parts:
        mat = src.materials[m]
        slot = mat.slots.get("base") or max(mat.slots.values(), key=lambda s: s.pixels.size, default=None)
        if slot is None:
            continue
        uv = slot.transform.apply(src.uv1 if slot.texcoord == 1 else src.uv0)
        f = mesh.indices[first:first + count]
        h, w = slot.pixels.shape[:2]
        dens[first:first + count] = texel_density(a3[first:first + count], uv_areas(uv, f) * w * h)
    return dens, a3


def weighted_percentile(x: np.ndarray, w: np.ndarray, q: float) -> float:
    keep = (x > 0) & (w > 0)
    if not keep.any():
        return 0.0
    order = np.argsort(x[keep])
    xs, cw = x[keep][order], np.cumsum(w[keep][order])
    return float(xs[min(np.searchsorted(cw, q / 100 * cw[-1]), len(xs) - 1)])


def atlas_size(src: Source, max_size: int) -> tuple[int, float]:
    """(side, median density): the power of two whose texels cover the surface at the source's
    area-weighted median density, at the packers' typical fill, capped by ``max_size``."""
    dens, a3 = source_density(src)
    median = weighted_percentile(dens, a3, 50)
    if median <= 0:
        return min(1024, max_size), 0.0
    side = math.sqrt(a3.sum() * median ** 2 / EXPECTED_FILL)
    return int(min(max(2 ** math.ceil(math.log2(side) - 0.05), MIN_SIZE), max_size)), median


def new_layout(src: Source, method: str, size: int, padding: int, ctx):
    """The chart layout of the source mesh packed into one [0, 1] atlas of ``size`` texels."""
    from texprep.geometry.unwrap import project
    from texprep.uv_options import uv_options

    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    mesh = Mesh(src.mesh.positions, src.mesh.indices, normals=src.mesh.normals, name=src.mesh.name)
    if method == "atlas":
        from texprep.geometry.atlas import AtlasOptions

        opts = uv_options("atlas", uv_space="atlas", atlas=AtlasOptions(resolution=size, padding=padding))
    elif method == "xatlas":
        from texprep.geometry.xatlas_unwrap import XatlasOptions

        opts = uv_options("xatlas", uv_space="atlas", xatlas=XatlasOptions(resolution=size, padding=padding))
    else:  # a projection's tiles, then its UV islands packed apart by xatlas's packer
        opts = uv_options(method, tile_size=1.0)
    layout = project(mesh, opts, ctx=ctx)
    if method not in ("atlas", "xatlas"):
        layout = _pack_islands(layout, mesh.positions, size, padding, ctx)
    return layout


def _pack_islands(layout, positions: np.ndarray, size: int, padding: int, ctx):
    """A projection's layout with its UV islands packed into [0, 1]. Box maps every face on its
    own vertices, so corners that share a point and a uv are welded first: the packer's islands
    are then the projection's connected pieces, not single faces (each padded). Islands that
    overlap themselves stay overlapped: measured and said by ``build``."""
    from texprep.geometry.atlas import AtlasOptions, _pack
    from texprep.isolate import Child
    from texprep.metrics.charts import weld_positions
    from texprep.types import UVLayout

    point = weld_positions(positions[layout.vmapping])
    q = np.round(layout.uv * 2 ** 20).astype(np.int64)  # uv to 1e-6 of a tile
    _, first, inverse = np.unique(np.column_stack([point, q]), axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    faces = inverse[layout.indices]
    zero = UVLayout(layout.uv[first], faces, layout.vmapping[first], layout.method, _islands(faces, len(first)),
                    layout.stats)  # the packer moves each island (chart id) on its own
    opts = AtlasOptions(resolution=size, padding=padding)
    label = f"packing the {layout.method} islands"
    if ctx is None or ctx.isolate:
        with Child("texprep.geometry.atlas_pack", timeout=ctx.timeout if ctx else None) as child:
            packed, _ = _pack(zero, opts, 1.0, child, label)
    else:
        packed, _ = _pack(zero, opts, 1.0, None, label)
    return UVLayout(packed.uv, packed.indices, packed.vmapping, layout.method, layout.chart_ids, packed.stats)


def _islands(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Island id per face: faces joined through shared (welded) uv vertices."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = np.repeat(np.arange(len(faces)), 3)
    graph = coo_matrix((np.ones(len(f)), (f, faces.ravel())), shape=(len(faces), n_vertices)).tocsr()
    _, labels = connected_components(graph @ graph.T, directed=False)
    return labels.astype(np.int64)


def build(src: Source, layout, size: int) -> Baked:
    """The new mesh: vertices = distinct (layout vertex, source vertex) pairs; new tangents."""
    from texprep.geometry.tangents import compute_tangents_with_map

    old = src.mesh
    corner_old = old.indices.ravel()
    corner_new = layout.indices.ravel()
    _, first, inverse = np.unique(corner_new * old.n_vertices + corner_old, return_index=True, return_inverse=True)
    o, n = corner_old[first], corner_new[first]
    mesh = Mesh(old.positions[o], inverse.reshape(-1, 3), normals=old.normals[o], uvs=layout.uv[n], name=old.name)
    mesh, vmap = compute_tangents_with_map(mesh)
    o = o[vmap]
    notes = []
    overlap = _overlap(mesh)
    if overlap > OVERLAP_WARN:
        notes.append(f"warning: {overlap:.1%} of the new UV area is covered twice ({layout.method} islands overlap "
                     "themselves); those texels hold one side only: use --method atlas or xatlas")
    return Baked(mesh, src.uv0[o], src.uv1[o], None if old.tangents is None else old.tangents[o],
                 np.asarray(layout.chart_ids), size, tuple(notes))


def _overlap(mesh: Mesh) -> float:
    from texprep.metrics.overlap import uv_overlap

    try:
        return float(uv_overlap(mesh.uvs, mesh.indices) or 0.0)
    except Exception:  # a measurement only: never the reason a transfer fails
        return 0.0
