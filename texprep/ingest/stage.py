"""The ingest pipeline stage: options checked when built, the pack ingested when it runs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from texprep.errors import InputError
from texprep.pipeline import Stage
from texprep.types import Asset


def ingest_stage(
    pack: str | Path,
    out_dir: str | Path,
    *,
    res: str | None = None,
    normal_convention: str | None = None,
    tile_size_m: float | None = None,
) -> Stage:
    """Stage ``material.ingest``: ingest ``pack`` into ``out_dir`` and attach it as the material."""
    pack, out_dir = Path(pack), Path(out_dir)
    if not pack.exists():
        raise InputError("texture pack not found", pack)
    if normal_convention not in (None, "gl", "dx"):
        raise InputError(f"normal convention must be 'gl' or 'dx', got {normal_convention!r}")
    if tile_size_m is not None and not (np.isfinite(tile_size_m) and tile_size_m > 0):
        raise InputError(f"tile size must be a positive number of metres, got {tile_size_m}")
    options: dict[str, Any] = {"pack": str(pack), "out_dir": str(out_dir), "res": res,
                               "normal_convention": normal_convention, "tile_size_m": tile_size_m}

    def run(asset: Asset) -> Asset:
        from texprep.ingest.writer import ingest_pack

        material = ingest_pack(pack, out_dir, res=res, normal_convention=normal_convention, tile_size_m=tile_size_m)
        return asset.replace(material=material)

    return Stage("material.ingest", options, run)
