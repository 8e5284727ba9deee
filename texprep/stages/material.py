"""Stage ``material.ingest``: attach a texture pack, ingested once into the run's shared cache.

A raw pack (folder or .zip) is ingested into ``cache/packs/<name>-<fingerprint>``: built in a
marked staging folder beside it and swapped in whole (texprep/atomic.py), so parallel cells
that ingest the same pack each see a whole copy; the folder is then trimmed to its size bound
(texprep/pack_cache.py). An already ingested folder (material.json) loads as it is.
"""

from __future__ import annotations

import hashlib
import json
import re
import tempfile
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

from texprep.checks import one_of, positive, positive_int
from texprep.context import RunContext
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import as_path, exactly_one, need_mesh
from texprep.types import Asset, MaterialPack

SAMPLES = ("tiles",)  # texprep.samples.packs.write_sample_pack
SAMPLE_SIZES = (16, 32, 64, 128, 256, 512, 1024)


@dataclass(frozen=True)
class IngestOptions:
    """``pack``: a folder or .zip (raw or ingested); ``sample``: the procedural sample pack."""

    pack: Path | None = None
    sample: str | None = None
    sample_size: int = 256  # pixels per side of the sample pack's maps
    res: str | None = None  # which resolution to take from a pack that has several: 1k, 2048
    normal_convention: str | None = None  # the source normal map's: "gl" or "dx" (None: detect)
    tile_size_m: float | None = None  # metres one tile covers (None: the pack's own, if any)
    # an output folder of its own (what `texprep ingest -o` writes) instead of the run's cache;
    # a str, not a path: it is written, so it is no input of the run
    out: str | None = None
    max_pixels: int | None = None  # refuse images with more pixels (None: ingest's default)
    max_memory: int | None = None  # bytes the ingest may use at its peak (None: ingest's default)
    force: bool = False  # rewrite ``out`` even when it is up to date

    def __post_init__(self) -> None:
        from texprep.ingest.pack import parse_res

        as_path(self, "pack")
        if self.out is not None and (not isinstance(self.out, str) or not self.out):
            object.__setattr__(self, "out", str(self.out))
        if self.out is not None and self.sample is not None:
            raise InputError("out: give a pack to ingest into a folder, not a sample")
        if not isinstance(self.force, bool):
            raise InputError(f"force must be true or false, got {self.force!r}")
        exactly_one(pack=self.pack, sample=self.sample)
        if self.sample is not None:
            one_of("sample", self.sample, SAMPLES)
        one_of("sample_size", self.sample_size, SAMPLE_SIZES)
        if self.normal_convention is not None:
            one_of("normal_convention", self.normal_convention, ("gl", "dx"))
        positive("tile_size_m", self.tile_size_m, "number of metres")
        positive_int("max_pixels", self.max_pixels)
        positive_int("max_memory", self.max_memory, "number of bytes")
        try:
            parse_res(self.res)
        except InputError:
            raise InputError(f"res must look like 1k, 2048 or 1024x512, got {self.res!r}") from None


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "pack"


def content_fingerprint(src: Path, options: IngestOptions) -> str:
    """sha256 over the pack's files (names + bytes), the ingest options and texprep's formats."""
    from texprep import __version__
    from texprep.ingest.hashing import FORMAT, sha256_file

    if src.is_dir():
        files = {
            p.relative_to(src).as_posix(): sha256_file(p)
            for p in sorted(src.rglob("*"))
            if p.is_file() and not any(part.startswith(".") for part in p.relative_to(src).parts)
        }
    elif src.is_file() and zipfile.is_zipfile(src):
        files = {src.name: sha256_file(src)}
    elif src.exists():
        raise InputError("texture pack must be a folder or a .zip file", src)
    else:
        raise InputError("texture pack not found", src)
    opts = {k: v for k, v in asdict(options).items() if k in ("res", "normal_convention", "tile_size_m")}
    blob = json.dumps({"format": FORMAT, "texprep": __version__, "files": files, "options": opts}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def cached_ingest(src: Path, name: str, options: IngestOptions, cache: Path) -> MaterialPack:
    """The pack ingested into ``cache/packs/<name>-<fp>``; the first of racing writers wins."""
    from texprep.ingest import MANIFEST_NAME, ingest_pack, load_pack
    from texprep.pack_cache import limit_bytes, touch, trim

    limit = limit_bytes()  # a bad $TEXPREP_CACHE_MB fails before the work
    dest = cache / "packs" / f"{_safe(name)}-{content_fingerprint(src, options)[:16]}"
    if (dest / MANIFEST_NAME).is_file():
        touch(dest)
        return load_pack(dest)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the pack cache: {exc.strerror}", dest.parent) from None
    # a marked staging folder swapped in whole (texprep/atomic.py): a killed ingest's leftovers
    # are removed by the next; a racing writer's identical copy may replace ours, never half
    try:
        ingest_pack(src, dest, res=options.res, normal_convention=options.normal_convention,
                    tile_size_m=options.tile_size_m)
    except InputError:
        if not (dest / MANIFEST_NAME).is_file():
            raise
        # a racing writer's entry landed between our check and our swap: the first one wins
        touch(dest)
        return load_pack(dest)
    trim(dest.parent, keep=dest, limit=limit)
    return load_pack(dest)


def resolve(options: IngestOptions, ctx: RunContext) -> MaterialPack:
    """The MaterialPack ``options`` name (ingesting into the cache when needed)."""
    from texprep.ingest import MANIFEST_NAME, load_pack

    cache = ctx.cache_root()
    if options.sample is not None:
        from texprep.samples.packs import write_sample_pack

        cache.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".sample-", dir=cache) as tmp:
            raw = write_sample_pack(Path(tmp) / "raw", size=options.sample_size, normal="dx")
            return cached_ingest(raw, f"sample_{options.sample}", options, cache)
    src = options.pack
    if src.is_dir() and (src / MANIFEST_NAME).is_file():
        return load_pack(src)
    return cached_ingest(src, src.stem if src.is_file() else src.name, options, cache)


def ingest_into(options: IngestOptions, ctx: RunContext) -> MaterialPack:
    """The pack ingested into ``options.out`` (texprep.ingest.ingest_pack: its own folder checks
    and atomic swap; ``ctx.overwrite`` as its overwrite)."""
    from texprep.ingest import DEFAULT_MAX_PIXELS, ingest_pack
    from texprep.ingest.imageio import DEFAULT_MAX_MEMORY

    return ingest_pack(
        options.pack, Path(options.out), res=options.res, normal_convention=options.normal_convention,
        tile_size_m=options.tile_size_m, force=options.force, overwrite=ctx.overwrite,
        max_pixels=DEFAULT_MAX_PIXELS if options.max_pixels is None else options.max_pixels,
        max_memory=DEFAULT_MAX_MEMORY if options.max_memory is None else options.max_memory,
    )


@register("material.ingest", IngestOptions)
def ingest(asset: Asset | None, options: IngestOptions, ctx: RunContext) -> Asset:
    """Attach a texture pack as the material (raw packs are ingested into the run's cache, or
    into ``out``); with no model before it, the asset is the pack alone (`texprep ingest`)."""
    pack = ingest_into(options, ctx) if options.out is not None else resolve(options, ctx)
    if asset is None:  # no mesh: the pack is what this stage list makes
        return Asset(mesh=None, material=pack)
    return asset.replace(material=pack)


@dataclass(frozen=True)
class SourceMaterialOptions:
    """``own_uvs``: the model keeps its own UVs (uv.as-is), so a textured material can stay."""

    own_uvs: bool = False


@register("material.source", SourceMaterialOptions)
def source_material(asset: Asset | None, options: SourceMaterialOptions, ctx: RunContext) -> Asset:
    """Keep a glTF model's own material where its UVs allow (docs/unwrap.md, "Materials")."""
    from texprep.gltf.source_material import read_source_material

    need_mesh(asset, "material.source")
    model = asset.source.model
    if model is None or Path(model).suffix.lower() not in (".gltf", ".glb"):
        return asset  # only glTF files carry a material texprep can keep
    cache = ctx.cache_root()
    try:
        cache.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix="source-", dir=cache))  # the maps live until the run ends
    except OSError as exc:
        raise InputError(f"cannot create the work folder: {exc.strerror}", cache) from None
    source = read_source_material(model, work, own_uvs=options.own_uvs)
    if source is None:
        return asset
    notes = (*asset.notes, *([source.note] if source.note else []))
    return asset.replace(material=source.pack, notes=notes)
