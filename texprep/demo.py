"""`texprep demo`: the main job on embedded procedural assets (nothing is downloaded).

Writes a sample pack, ingests it, unwraps each sample model with every method, writes the .glb
files and measures the distortion, so each stage of the tool runs end to end.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from texprep.geometry.unwrap import METHODS, UnwrapOptions, unwrap

DEMO_MODELS = ("bust", "capsule", "torus")
DEMO_TILE_M = 0.25  # one texture tile per 25 cm: the sample models are about 1 m tall


def run_demo(
    out_dir: str | Path = "texprep-demo",
    *,
    methods: tuple[str, ...] = METHODS,
    models: tuple[str, ...] = DEMO_MODELS,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run every stage on the procedural samples; returns a JSON-ready summary."""
    from texprep.atomic import atomic_dir
    from texprep.errors import InputError
    from texprep.gltf import write_glb
    from texprep.ingest import ingest_pack
    from texprep.metrics.distortion import measure_layout
    from texprep.samples.models import MODELS
    from texprep.samples.packs import write_sample_pack

    say = progress or (lambda _m: None)
    out = Path(out_dir)
    for folder in (out, *out.parents):  # the first existing one must be a folder
        if folder.exists():
            if not folder.is_dir():
                raise InputError("demo output must be a folder, not a file", folder)
            break
    say("writing the procedural sample pack")
    raw = out / "sample-pack-raw"
    with atomic_dir(raw) as tmp:  # fresh each run: stray files there would join the pack
        write_sample_pack(tmp, normal="dx")
    say("ingesting it")
    pack = ingest_pack(raw, out / "sample-pack", tile_size_m=DEMO_TILE_M)
    results: list[dict[str, Any]] = []
    for model in models:
        mesh = MODELS[model]()
        for method in methods:
            say(f"{model}: {method}")
            opts = UnwrapOptions(method=method, tile_size=DEMO_TILE_M, label=f"{model}")
            row: dict[str, Any] = {"model": model, "method": method, "triangles": mesh.n_faces}
            try:
                asset = unwrap(mesh, options=opts).replace(material=pack)
                glb = write_glb(asset, out / "glb" / f"{model}_{method}.glb")
                m = measure_layout(mesh, asset.uv_layout)
            except Exception as exc:  # one failing cell must not stop the demo
                row["error"] = str(exc)
                results.append(row)
                continue
            row.update(
                glb=str(glb),
                bytes=glb.stat().st_size,
                seam_vertices=asset.meta["seam_vertices"],
                l2_stretch=m["l2_stretch"],
                linf_stretch=m["linf_stretch"],
                angle_mean=m["angle"]["mean"],
                area_mean_abs_log=m["area"]["mean_abs_log"],
                flipped=m["flipped_faces"],
                charts=m["charts"],
            )
            results.append(row)
    return {
        "out_dir": str(out),
        "pack": {"name": pack.name, "roles": sorted(pack.maps), "resolution": list(pack.resolution),
                 "manifest": str(out / "sample-pack" / "material.json")},
        "results": results,
    }
