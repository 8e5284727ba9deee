"""`texprep unwrap` as a library call: model file (+ pack) -> .glb, with a summary dict."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from texprep.errors import InputError
from texprep.geometry.unwrap import UnwrapOptions, unwrap
from texprep.types import Asset, MaterialPack


def resolve_pack(pack: str | Path, workdir: Path) -> MaterialPack:
    """An ingested pack (has material.json) as is; a raw pack or .zip is ingested into workdir."""
    from texprep.ingest import ingest_pack, load_pack

    pack = Path(pack)
    if (pack / "material.json").is_file():
        return load_pack(pack)
    return ingest_pack(pack, workdir / "pack")


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.0f} kB"


def _tris(n: int) -> str:
    return f"{n / 1000:.0f}k tris" if n >= 10000 else f"{n} tris"


def unwrap_file(
    model: str | Path,
    out: str | Path,
    options: UnwrapOptions,
    *,
    pack: str | Path | None = None,
    tile_size_given: bool = True,
    report: bool = False,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Load ``model``, unwrap it with ``options``, write ``out`` (.glb); return a summary."""
    from texprep.geometry.io import load_mesh
    from texprep.gltf import write_glb

    model, out = Path(model), Path(out)
    if out.suffix.lower() != ".glb":
        raise InputError("output must be a .glb file", out)
    say = progress or (lambda _msg: None)
    say("loading")
    mesh = load_mesh(model)
    with tempfile.TemporaryDirectory(prefix="texprep-") as tmp:
        material = None
        if pack is not None:
            say("reading pack")
            material = resolve_pack(pack, Path(tmp))
            if not tile_size_given and material.tile_size_m:
                options = replace(options, tile_size=float(material.tile_size_m))
            width, height = material.resolution
            if width and height and width != height:  # a non-square tile: keep its texels square
                options = replace(options, texel_aspect=width / height)
        say(f"unwrapping ({options.method})")
        options = replace(options, label=options.label or model.name)
        asset = unwrap(Asset(mesh=mesh, material=material), options=options)
        say("writing glb")
        write_glb(asset, out)
    stats = dict(asset.meta["uv_stats"])
    summary = {
        "model": str(model),
        "output": str(out),
        "method": asset.meta["method"],
        "requested_method": options.method,
        "triangles": mesh.n_faces,
        "source_vertices": mesh.n_vertices,
        "vertices": asset.mesh.n_vertices,
        "seam_vertices": asset.meta["seam_vertices"],
        "charts": asset.uv_layout.n_charts if asset.uv_layout is not None else 0,
        "tile_size": options.tile_size,
        "texel_aspect": options.texel_aspect,
        "bytes": out.stat().st_size,
        "uv_stats": stats,
        "material": material.name if material is not None else None,
    }
    method_text = asset.meta["method"]
    if options.method == "auto":
        method_text = f"auto -> {method_text} (lowest L2 stretch)"
    if report:
        from texprep.metrics.distortion import measure_layout

        summary["metrics"] = measure_layout(mesh, asset.uv_layout, texel_aspect=options.texel_aspect)
    summary["line"] = (
        f"{model.name} ({_tris(mesh.n_faces)}) -> {out.name} ({_size(summary['bytes'])}), "
        f"{method_text}, {summary['seam_vertices']} seam vertices"
    )
    return summary
