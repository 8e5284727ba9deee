"""Small textured assets for the web tests, built through texprep's own stage list."""

from __future__ import annotations

from pathlib import Path

from texprep import registry
from texprep.context import RunContext
from texprep.samples.packs import write_sample_pack


def textured_stages(tmp: Path, sample: str = "torus", size: int = 128) -> list:
    """load sample -> ingest a generated pack -> box UVs -> tangents (the asset export.* writes)."""
    pack = write_sample_pack(tmp / "raw-pack", size=size, normal="gl")
    return [registry.make("load", sample=sample), registry.make("material.ingest", pack=pack),
            registry.make("uv.box"), registry.make("tangents")]


def write_web(tmp: Path, name: str = "web.glb", **options) -> tuple[Path, dict]:
    """Run the textured stages + export.web with ``options``; (glb path, asset.outputs.web)."""
    ctx = RunContext(out_dir=tmp, cache_dir=tmp / "cache", isolate=False)
    stages = [*textured_stages(tmp), registry.make("export.web", name=name, **options)]
    asset = registry.run(stages, None, ctx)
    return Path(asset.outputs.glb), asset.outputs.web


def write_plain(tmp: Path, name: str = "plain.glb") -> Path:
    ctx = RunContext(out_dir=tmp, cache_dir=tmp / "cache", isolate=False)
    asset = registry.run([*textured_stages(tmp), registry.make("export.glb", name=name)], None, ctx)
    return Path(asset.outputs.glb)
