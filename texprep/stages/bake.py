"""Bake stages ``subdivide``, ``displace``, ``weld`` and ``textures`` (docs/bake.md).

``subdivide`` splits every face into four per level on welded positions (UVs per corner), so
UV seams cannot crack; ``displace`` moves the welded vertices by the pack's height map and
recomputes normals (run ``tangents`` after it); ``weld`` merges vertices whose written
attributes agree; ``textures`` resizes and re-encodes the material's maps for the glb.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import finite, need_mesh, one_of, positive
from texprep.types import Asset, MaterialPack, TextureMap

DEFAULT_MAX_FACES = 1_000_000  # auto's cap when max_faces is not given
DEFAULT_SCALE_PER_TILE = 0.02  # displacement amount when neither options nor manifest say: 2% of a tile
DEFAULT_MIDLEVEL = 0.5
MAX_SCALE = 1e30  # displacement scales at or past it leave float32 (3.4e38) once squared in metrics
TEXTURE_FORMATS = ("png", "jpeg", "webp")
GLB_ROLES = ("albedo", "arm", "normal")  # the maps gather embeds


@dataclass(frozen=True)
class SubdivideOptions:
    """``level``: "auto" or a number of 4x splits; auto: one vertex per ``texels_per_vertex``."""

    level: int | str = "auto"
    scheme: str = "midpoint"
    texels_per_vertex: float = 4.0
    max_faces: int | None = None  # auto's cap (default 1M); with a number level, an error past it
    weld: str = "position"
    normals: bool = True  # smooth normals on the result; the bake's list skips them (displace makes its own)

    def __post_init__(self) -> None:
        from texprep.geometry.subdivide import SCHEMES

        if isinstance(self.level, str):
            one_of("level", self.level, ("auto",))
        elif isinstance(self.level, bool) or self.level < 0:
            raise InputError(f"level must be 'auto' or a whole number >= 0, got {self.level!r}")
        one_of("scheme", self.scheme, SCHEMES)
        one_of("weld", self.weld, ("position", "source"))
        positive("texels_per_vertex", self.texels_per_vertex)
        if self.max_faces is not None and (isinstance(self.max_faces, bool) or self.max_faces < 1):
            raise InputError(f"max_faces must be a whole number >= 1, got {self.max_faces!r}")


def _label(asset: Asset) -> object:
    return asset.meta.get("model") or asset.mesh.name


@register("subdivide", SubdivideOptions)
def subdivide(asset: Asset | None, options: SubdivideOptions, ctx: RunContext) -> Asset:
    """Split each face into 4 per level (Loop or midpoint) on welded positions, UVs per corner."""
    from texprep.geometry import displace as disp
    from texprep.geometry import subdivide as sub
    from texprep.geometry.normals import smooth_normals

    need_mesh(asset, "subdivide")
    if asset.mesh.uvs is None:
        raise InputError("subdivide needs UVs: put a uv stage before it", _label(asset))
    welded = sub.weld(asset.mesh, options.weld)
    faces = len(welded.faces)
    info: dict = {"scheme": options.scheme, "faces_before": faces, "requested": options.level}
    if options.level == "auto":
        dmap = asset.material.get("displacement") if asset.material is not None else None
        cap = options.max_faces or DEFAULT_MAX_FACES
        if dmap is None:
            if faces > cap:
                raise InputError(f"the model already has {faces:,} faces, more than max_faces {cap:,}", _label(asset))
            level, info["auto"] = 0, {"reason": "no displacement map: nothing to resolve"}
        else:
            try:
                level, info["auto"] = disp.auto_level(welded, (dmap.width, dmap.height), options.texels_per_vertex, cap)
            except InputError as exc:
                raise InputError(exc.message, _label(asset)) from None
    else:
        level = int(options.level)
        made = faces * 4**level
        if options.max_faces is not None and made > options.max_faces:
            raise InputError(f"level {level} makes {made:,} faces from {faces:,}, more than max_faces "
                             f"{options.max_faces:,}", _label(asset))
    try:
        out = sub.subdivide(welded, level, options.scheme)
    except InputError as exc:
        raise InputError(exc.message, _label(asset)) from None
    info.update(level=level, faces=len(out.faces), welded_vertices=len(out.positions))
    mesh = out.mesh(asset.mesh.name, normals=smooth_normals(out.positions, out.faces) if options.normals else None)
    return asset.replace(mesh=mesh, uv_layout=None, meta={"subdivide": info, "source_vertex": mesh.source_vertex})


@dataclass(frozen=True)
class DisplaceOptions:
    """``scale`` (model units per unit of height) and ``midlevel`` (the height that stays put).

    None takes the manifest's ``displacement.scale`` / ``midlevel``, else 2% of a tile and 0.5.
    ``scale_with_repeat`` divides the scale by the projection's repeat (relative relief constant).
    """

    scale: float | None = None
    midlevel: float | None = None
    scale_with_repeat: bool = False
    weld: str = "source"
    measure: bool = True  # the bake error in meta; False leaves it to ``bake_error_of`` (a job's thread)

    def __post_init__(self) -> None:
        one_of("weld", self.weld, ("position", "source"))
        finite("midlevel", self.midlevel)
        if self.scale is not None and (isinstance(self.scale, bool) or not (
                isinstance(self.scale, (int, float)) and np.isfinite(self.scale) and abs(self.scale) < MAX_SCALE)):
            raise InputError(f"scale must be a finite number of model units below {MAX_SCALE:g} "
                             f"(a glb holds float32 positions), got {self.scale!r}")
        if self.midlevel is not None and not 0.0 <= self.midlevel <= 1.0:
            raise InputError(f"midlevel must be a number in [0, 1], got {self.midlevel!r}")


def _manifest_number(pack: MaterialPack, key: str) -> float | None:
    disp = pack.manifest.get("displacement")
    value = disp.get(key) if isinstance(disp, dict) else None
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def displacement_amount(asset: Asset, options: DisplaceOptions) -> tuple[float, float]:
    """(scale, midlevel): the options, else the manifest, else the defaults; repeat applied."""
    pack = asset.material
    stats = asset.meta.get("uv_stats") or {}
    scale = options.scale if options.scale is not None else _manifest_number(pack, "scale")
    if scale is None:
        scale = DEFAULT_SCALE_PER_TILE * float(stats.get("tile_size") or 1.0)
    midlevel = options.midlevel if options.midlevel is not None else _manifest_number(pack, "midlevel")
    if options.scale_with_repeat and stats.get("repeat"):
        scale /= float(stats["repeat"])
    return scale, DEFAULT_MIDLEVEL if midlevel is None else midlevel


def _user_file(pack: MaterialPack, tmap: TextureMap) -> Path:
    """The pack file a map was ingested from (the manifest's source), else the map itself."""
    src = pack.manifest.get("source") or {}
    entry = ((pack.manifest.get("maps") or {}).get(tmap.role) or {}).get("sources") or [{}]
    if src.get("kind") == "dir" and src.get("path") and entry[0].get("file"):
        return Path(src["path"]) / entry[0]["file"]
    return tmap.path


def _source_depth(pack: MaterialPack, stored: int) -> int:
    """Bit depth of the map the pack came with (ingest widens an 8-bit height to 16-bit PNG)."""
    entry = (pack.manifest.get("maps") or {}).get("displacement") or {}
    depths = [s.get("bit_depth") for s in entry.get("sources", ()) if isinstance(s, dict)]
    depths = [d for d in depths if isinstance(d, int)]
    return min([stored, *depths])


@register("displace", DisplaceOptions)
def displace(asset: Asset | None, options: DisplaceOptions, ctx: RunContext) -> Asset:
    """Move welded vertices along smooth normals by (h - midlevel) * scale; new normals."""
    from texprep.geometry import displace as disp
    from texprep.geometry import subdivide as sub
    from texprep.geometry.normals import smooth_normals

    need_mesh(asset, "displace")
    welded = sub.weld(asset.mesh, options.weld)
    dmap = asset.material.get("displacement") if asset.material is not None else None
    notes = list(asset.meta.get("notes", ()))
    if dmap is None or dmap.path is None:
        name = asset.material.name if asset.material is not None else "the model"
        notes.append(f"note: {name} has no displacement map: baked without displacing")
        normals = smooth_normals(welded.positions, welded.faces)
        mesh = welded.mesh(asset.mesh.name, normals=normals)
        return asset.replace(mesh=mesh, meta={"notes": tuple(notes), "displacement": None, "bake_error": None,
                                              "source_vertex": mesh.source_vertex})
    scale, midlevel = displacement_amount(asset, options)
    disp.check_relief(welded.positions, scale, midlevel, _label(asset))  # before any vertex moves
    try:
        height = disp.load_height(dmap.path, _source_depth(asset.material, dmap.bit_depth))
    except InputError as exc:  # name the user's file, not the ingested copy in the cache
        raise InputError(exc.message, _user_file(asset.material, dmap)) from None
    if height.bit_depth < 16:
        notes.append(f"warning: the displacement map is {height.bit_depth}-bit: expect banding "
                     f"(steps of {abs(scale) / 255:.3g} model units); a 16-bit map bakes smoothly")
    out = disp.displace(welded, height, scale, midlevel, measure=options.measure)
    mesh = sub.Subdivided(out.positions, welded.faces, welded.uvs, welded.uv_faces, welded.uv_to_pos).mesh(
        asset.mesh.name, normals=out.normals)
    info = {"map": dmap.path.name, "bit_depth": height.bit_depth, "scale": scale, "midlevel": midlevel,
            "weld": options.weld, "offset_min": float(out.offset.min()), "offset_max": float(out.offset.max())}
    return asset.replace(mesh=mesh, meta={"notes": tuple(notes), "displacement": info, "bake_error": out.error,
                                          "source_vertex": mesh.source_vertex})


def bake_error_of(before: Asset, after: Asset) -> dict | None:
    """The bake error ``displace`` (measure=True) puts in meta, from its input and output assets:
    the same numbers (tests/test_bake.py), for a job that measures beside the next stages."""
    info = after.meta.get("displacement")
    if not info:
        return None
    return bake_error_against(bake_reference(before, info["weld"]), after)


def bake_reference(before: Asset, weld: str = "source"):
    """The bake error's part that needs only displace's input (``geometry.displace.error_reference``),
    so a job can compute it while displace runs; None without a displacement map."""
    from texprep.geometry import displace as disp
    from texprep.geometry import subdivide as sub
    from texprep.geometry.normals import smooth_normals

    dmap = before.material.get("displacement") if before.material is not None else None
    if dmap is None or dmap.path is None:
        return None
    welded = sub.weld(before.mesh, weld)
    height = disp.load_height(dmap.path)
    normals = smooth_normals(welded.positions, welded.faces)
    return welded, height, weld, disp.error_reference(welded, normals, height)


def bake_error_against(reference, after: Asset) -> dict | None:
    """``bake_error_of`` from ``bake_reference(before)`` and displace's output asset."""
    from texprep.geometry import displace as disp
    from texprep.geometry import subdivide as sub

    info = after.meta.get("displacement")
    if not info or reference is None:
        return None
    welded, height, weld, ref = reference
    if weld != info["weld"]:
        raise ValueError(f"the reference welds by {weld}, displace by {info['weld']}")
    baked = sub.weld(after.mesh, "source").positions  # its source_vertex is the welded vertex
    return disp.error_against(ref, welded, baked, height, info["scale"], info["midlevel"])


@dataclass(frozen=True)
class WeldOptions:
    """No options: merge vertices whose float32 position, normal, UVs and tangent agree."""


@register("weld", WeldOptions)
def weld(asset: Asset | None, options: WeldOptions, ctx: RunContext) -> Asset:
    """Merge vertices whose written attributes agree (the glb is as small as the data allows)."""
    from texprep.geometry.subdivide import weld_vertices

    need_mesh(asset, "weld")
    mesh = weld_vertices(asset.mesh)
    return asset.replace(mesh=mesh, meta={"welded_vertices": asset.mesh.n_vertices - mesh.n_vertices})


@dataclass(frozen=True)
class TexturesOptions:
    """``max_size``: longest side in pixels (None: as they are); ``format``: png, jpeg, webp or None."""

    max_size: int | None = None
    format: str | None = None
    quality: int = 90  # jpeg / webp quality

    def __post_init__(self) -> None:
        if self.max_size is not None and (isinstance(self.max_size, bool) or self.max_size < 1):
            raise InputError(f"max_size must be a whole number of pixels >= 1, got {self.max_size!r}")
        if self.format is not None:
            one_of("format", self.format, TEXTURE_FORMATS)
        if isinstance(self.quality, bool) or not 1 <= self.quality <= 100:
            raise InputError(f"quality must lie in 1..100, got {self.quality!r}")


@register("textures", TexturesOptions)
def textures(asset: Asset | None, options: TexturesOptions, ctx: RunContext) -> Asset:
    """Resize (longest side <= max_size) and re-encode the maps the glb embeds; a map the ingest
    only re-encoded (same pixels as its one source file) is embedded as that smaller file."""
    need_mesh(asset, "textures")
    pack = asset.material
    if pack is None or "gltf_material" in pack.manifest:
        return asset
    folder = ctx.cache_root() / "textures"
    maps = dict(pack.maps)
    for role in GLB_ROLES:
        tmap = pack.get(role)
        if tmap is not None and tmap.path is not None:
            new = _reencode(tmap, options, folder)
            ours = pack.root is not None and Path(pack.root).resolve().is_relative_to(ctx.cache_root().resolve())
            # only a manifest this run's cache wrote may point outside the pack (docs/safety.md)
            maps[role] = _source_file(pack, tmap, folder) if new is tmap and options.format is None and ours else new
    return asset.replace(material=MaterialPack(pack.name, maps, pack.resolution, pack.tile_size_m,
                                               pack.manifest, pack.root))


def _source_file(pack: MaterialPack, tmap: TextureMap, folder: Path) -> TextureMap:
    """``tmap`` as its pack's source file when that is a smaller PNG/JPEG with the very same
    pixels (ingest wrote a JPEG normal map as PNG, unchanged): fewer bytes, nothing lost.

    The verdict is kept in ``folder`` under both files' sha256, so a warm run decodes nothing.
    """
    import hashlib

    from texprep.ingest import imageio

    entry = (pack.manifest.get("maps") or {}).get(tmap.role) or {}
    sources = entry.get("sources") or []
    src = pack.manifest.get("source") or {}
    if len(sources) != 1 or src.get("kind") != "dir" or not src.get("path") or not sources[0].get("sha256"):
        return tmap
    one = sources[0]
    path = Path(src["path"]) / str(one.get("file"))
    try:
        if (one.get("format") not in ("jpeg", "png") or (one.get("width"), one.get("height")) != (tmap.width, tmap.height)
                or path.stat().st_size >= tmap.path.stat().st_size):
            return tmap
        if hashlib.sha256(path.read_bytes()).hexdigest() != one["sha256"]:
            return tmap  # the source changed since the ingest: the ingested copy is the truth
        verdict = folder / f"same-pixels-{tmap.sha256}-{one['sha256']}" if tmap.sha256 else None
        if verdict is None or not verdict.exists():
            if not np.array_equal(imageio.read(path, channels=tmap.channels)[0], imageio.read(tmap.path)[0]):
                return tmap
            if verdict is not None:
                folder.mkdir(parents=True, exist_ok=True)
                verdict.touch()
    except (OSError, InputError, ValueError):
        return tmap  # anything unexpected: keep the ingested map
    return TextureMap(tmap.role, path, tmap.width, tmap.height, tmap.channels, tmap.bit_depth, tmap.colorspace,
                      source=tmap.source, sha256=one["sha256"], normal_convention=tmap.normal_convention)


def _reencode(tmap: TextureMap, options: TexturesOptions, folder: Path) -> TextureMap:
    """One map resized and encoded into ``folder`` (named by its content and the options)."""
    big = options.max_size is not None and max(tmap.width, tmap.height) > options.max_size
    fmt = options.format or ("png" if big else None)
    if fmt is None:
        return tmap
    # imported only here: Pillow's import is 0.02 s of a bake that embeds the maps as they are
    import hashlib
    import io

    from PIL import Image

    from texprep.atomic import write_bytes
    from texprep.ingest import imageio

    pixels, _ = imageio.read(tmap.path)
    if pixels.dtype != np.uint8:  # glb textures are 8-bit for jpeg/webp; png keeps 8 too (web viewers)
        pixels = (np.clip(pixels.astype(np.float64) / (65535.0 if pixels.dtype == np.uint16 else 1.0), 0, 1)
                  * 255.0 + 0.5).astype(np.uint8)
    img = Image.fromarray(pixels[..., 0] if pixels.shape[2] == 1 else pixels[..., :4])
    if fmt == "jpeg" and img.mode == "RGBA":
        img = img.convert("RGB")
    if big:
        ratio = options.max_size / max(tmap.width, tmap.height)
        img = img.resize((max(1, round(tmap.width * ratio)), max(1, round(tmap.height * ratio))), Image.LANCZOS)
    buf = io.BytesIO()
    kw = {"quality": options.quality} if fmt in ("jpeg", "webp") else {}
    img.save(buf, format=fmt.upper(), **kw)
    data = buf.getvalue()
    ext = {"png": ".png", "jpeg": ".jpg", "webp": ".webp"}[fmt]
    path = folder / f"{tmap.role}-{hashlib.sha256(data).hexdigest()[:16]}{ext}"
    folder.mkdir(parents=True, exist_ok=True)
    if not path.exists():
        write_bytes(path, data)
    return TextureMap(tmap.role, path, img.width, img.height, len(img.getbands()), 8, tmap.colorspace,
                      source=tmap.source, normal_convention=tmap.normal_convention)
