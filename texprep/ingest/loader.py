"""load_pack: an ingested folder from its material.json, a raw pack as a plan of its sources."""

from __future__ import annotations

from pathlib import Path

from texprep.ingest import imageio
from texprep.ingest.manifest import pack_from_manifest, read_manifest
from texprep.ingest.pack import colorspace, plan_pack, plan_summary
from texprep.ingest.source import open_pack
from texprep.types import MaterialPack, TextureMap


def load_pack(
    path: str | Path,
    *,
    res: str | None = None,
    normal_convention: str | None = None,
    max_pixels: int = imageio.DEFAULT_MAX_PIXELS,
    max_memory: int = imageio.DEFAULT_MAX_MEMORY,
) -> MaterialPack:
    """Read a pack without writing anything.

    An ingested folder (with material.json) loads as written, after checking that every file
    it names lies inside the folder and still has its recorded sha256. A raw folder or .zip is scanned
    and the chosen files become TextureMaps pointing at the sources (``path`` is None for zip
    members, whose ``source`` is "pack.zip:member"); ``normal_convention`` is the source's.
    """
    path = Path(path)
    if path.is_dir() and (manifest := read_manifest(path)) is not None:
        return pack_from_manifest(path, manifest, verify=True)  # files inside, hashes as recorded
    with open_pack(path, max_bytes=max_pixels * 16) as (kind, files):
        plan = plan_pack(path, kind, files, res=res, normal_convention=normal_convention,
                         max_pixels=max_pixels, max_memory=max_memory)
    maps = {}
    for role, c in plan.chosen.items():
        i = c.info
        maps[role] = TextureMap(
            role=role, path=c.file.path if kind == "dir" else None, width=i.width, height=i.height,
            channels=i.channels, bit_depth=i.bit_depth, colorspace=colorspace(role),
            source=c.file.name if kind == "dir" else c.file.label, sha256=c.sha256,
            normal_convention=plan.normal_convention if role == "normal" else None,
        )
    options = {"res": res, "normal_convention": normal_convention}
    return MaterialPack(name=plan.name, maps=maps, resolution=plan.resolution,
                        manifest={**plan_summary(plan), "options": options}, root=path)
