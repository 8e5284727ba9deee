"""Stage ``bake.ao``: the geometry's own ambient occlusion, baked onto UV set 1 (TEXCOORD_1).

A tiling material (a pack on world-scaled TEXCOORD_0) cannot hold contact shadows: its texels
repeat. So the mesh gets a second, non-overlapping UV set (texprep's fast charts packed into
[0, 1], unless it has one), the AO of its own geometry is baked there on the GL context
(texprep.transfer.ao: hemisphere depth maps) and the glb writes it as ``occlusionTexture`` with
``texCoord = 1`` (docs/transfer.md, "AO model"; docs/bake.md). Run it after the stages that move
vertices (displace) and before ``tangents``: its charts split vertices along their seams.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import need_mesh
from texprep.types import Asset, MaterialPack, TextureMap

MAX_RAYS = 1024
SIZES = tuple(2 ** k for k in range(6, 13))  # 64 .. 4096 texels a side


@dataclass(frozen=True)
class AoOptions:
    """``rays``: directions per hemisphere; ``distance``: occluders farther than this (model units)
    are ignored (None: all); ``size``: the AO map's side; ``padding``: texels between its charts."""

    rays: int = 64
    distance: float | None = None
    size: int = 1024
    padding: int = 4

    def __post_init__(self) -> None:
        if isinstance(self.rays, bool) or not isinstance(self.rays, int) or not 1 <= self.rays <= MAX_RAYS:
            raise InputError(f"rays must be a whole number in [1, {MAX_RAYS}], got {self.rays!r}")
        if self.distance is not None and (isinstance(self.distance, bool) or not isinstance(self.distance, int | float)
                                          or not np.isfinite(self.distance) or self.distance <= 0):
            raise InputError(f"distance must be a positive number of model units, got {self.distance!r}")
        if isinstance(self.size, bool) or self.size not in SIZES:
            raise InputError(f"size must be a power of two in [{SIZES[0]}, {SIZES[-1]}], got {self.size!r}")
        if isinstance(self.padding, bool) or not isinstance(self.padding, int) or not 0 <= self.padding <= 64:
            raise InputError(f"padding must be a whole number of texels in [0, 64], got {self.padding!r}")


def _with_atlas_set(asset: Asset, options: AoOptions, ctx: RunContext) -> Asset:
    """``asset`` with UV set 1 laid out by ``uv.atlas`` (packed into [0, 1]) when it has none."""
    from texprep.geometry.atlas import AtlasOptions
    from texprep.stages.uv import AtlasStageOptions, atlas

    if asset.mesh.uvs1 is not None:
        return asset
    packing = AtlasOptions(resolution=options.size, padding=options.padding)
    uv_meta = {k: asset.meta[k] for k in ("method", "requested_method", "options", "uv_stats", "seam_vertices")
               if k in asset.meta}
    out = atlas(asset, AtlasStageOptions(uv_space="atlas", atlas=packing, uv_set=1), ctx)
    return out.replace(meta=uv_meta)  # set 0's description stays the job's (set 1's is under "uv1")


@register("bake.ao", AoOptions)
def bake_ao(asset: Asset | None, options: AoOptions, ctx: RunContext) -> Asset:
    """Bake the mesh's own ambient occlusion onto UV set 1 (laid out if missing) as the occlusion map."""
    from texprep.transfer import ao

    need_mesh(asset, "bake.ao")
    if asset.mesh.uvs is None:
        raise InputError("bake.ao needs UV set 0 first: put a uv stage before it", asset.meta.get("model"))
    asset = _with_atlas_set(asset, options, ctx)
    mesh = asset.mesh
    if mesh.normals is None:
        from texprep.geometry.io import smooth_normals

        mesh = mesh.replace(normals=smooth_normals(mesh.positions, mesh.indices))
    if not (np.all(mesh.uvs1 >= -1e-6) and np.all(mesh.uvs1 <= 1 + 1e-6)):
        raise InputError("bake.ao: UV set 1 leaves [0, 1]; the AO map needs a packed atlas there", asset.meta.get("model"))
    values, covered, stats = ao.bake_texels(mesh, mesh.uvs1, options.size, options.rays, options.distance)
    tmap = _write_map(ao.filled(values, covered), ctx)
    pack = asset.material
    maps = {**(pack.maps if pack is not None else {}), ao.AO_ROLE: tmap}
    if pack is None:
        pack = MaterialPack(mesh.name, maps, (options.size, options.size))
    else:
        pack = MaterialPack(pack.name, maps, pack.resolution, pack.tile_size_m, pack.manifest, pack.root)
    return asset.replace(mesh=mesh, material=pack, meta={"ao": {**stats, "size": options.size, "uv_set": 1}})


def _write_map(values: np.ndarray, ctx: RunContext) -> TextureMap:
    """The AO (size, size) in [0, 1] as an 8-bit grey PNG in the run's cache (named by content)."""
    import io

    from PIL import Image

    from texprep.transfer.ao import AO_ROLE

    px = np.clip(np.rint(values * 255), 0, 255).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(px, "L").save(buf, format="PNG", compress_level=6)
    data = buf.getvalue()
    digest = hashlib.sha256(data).hexdigest()
    folder = Path(ctx.cache_root()) / "ao"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"ao-{digest[:16]}.png"
        if not path.is_file() or path.is_symlink():
            tmp = folder / f".{path.name}.{digest[16:24]}.tmp"
            tmp.write_bytes(data)
            tmp.replace(path)
    except OSError as exc:
        raise InputError(f"cannot write the AO map: {exc.strerror or exc}", folder) from None
    return TextureMap(AO_ROLE, path, px.shape[1], px.shape[0], 1, 8, "linear",
                      source="bake.ao", sha256=digest)
