"""xatlas packing the atlas method's charts: the one call its isolated child runs.

Kept apart from atlas.py so the child imports only numpy and xatlas (texprep.isolate.Child
imports this module while the parent is still charting).
"""

from __future__ import annotations

import numpy as np
import xatlas as xa


def pack_child(uv: np.ndarray, indices: np.ndarray, charts: np.ndarray, pack_kw: dict) -> dict:
    """xatlas packs the given charts (material = chart, so overlapping charts stay apart)."""
    atlas = xa.Atlas()
    atlas.add_uv_mesh(uv.astype(np.float32), indices.astype(np.uint32), charts.astype(np.uint32)[:, None])
    opts = xa.PackOptions()
    for key, value in pack_kw.items():
        setattr(opts, key, value)
    atlas.generate(pack_options=opts)
    vmapping, out_indices, out_uv = atlas.get_mesh(0)
    return {
        "vmapping": vmapping, "indices": out_indices, "uv": out_uv, "width": int(atlas.width),
        "height": int(atlas.height), "atlas_count": int(atlas.atlas_count),
        "texels_per_unit": float(atlas.texels_per_unit),
        "utilization": [float(atlas.get_utilization(i)) for i in range(atlas.atlas_count)],
    }  # fmt: skip
