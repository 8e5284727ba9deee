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
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run every stage on the procedural samples; returns a JSON-ready summary.

    ``out_dir`` is built in a staging folder and swapped in whole; an existing one is replaced
    only if it is an earlier demo's unedited output, or with ``overwrite`` (docs/safety.md).
    """
    from texprep.atomic import atomic_dir
    from texprep.ownership import check_output_dir, write_record

    out = Path(out_dir)
    check_output_dir(out, "demo", overwrite=overwrite, utf8=True)  # before the work, not after
    with atomic_dir(out, verify=lambda: check_output_dir(out, "demo", overwrite=overwrite)) as tmp:
        pack, results = _run(tmp, out, methods, models, progress or (lambda _m: None))
        write_record(tmp, "demo")
    return {
        "out_dir": str(out),
        "pack": {"name": pack.name, "roles": sorted(pack.maps), "resolution": list(pack.resolution),
                 "manifest": str(out / "sample-pack" / "material.json")},
        "results": results,
    }


def _run(tmp: Path, out: Path, methods, models, say) -> tuple[Any, list[dict[str, Any]]]:
    """The demo's work, written into ``tmp`` (staging); paths in the rows name ``out``."""
    from texprep.gltf import write_glb
    from texprep.ingest import ingest_pack
    from texprep.metrics.distortion import measure_layout
    from texprep.samples.models import MODELS
    from texprep.samples.packs import write_sample_pack

    say("writing the procedural sample pack")
    raw = tmp / "sample-pack-raw"
    write_sample_pack(raw, normal="dx")
    say("ingesting it")
    pack = ingest_pack(raw, tmp / "sample-pack", tile_size_m=DEMO_TILE_M)
    results: list[dict[str, Any]] = []
    for model in models:
        mesh = MODELS[model]()
        for method in methods:
            say(f"{model}: {method}")
            opts = UnwrapOptions(method=method, tile_size=DEMO_TILE_M, label=f"{model}")
            row: dict[str, Any] = {"model": model, "method": method, "triangles": mesh.n_faces}
            try:
                asset = unwrap(mesh, options=opts).replace(material=pack)
                m = measure_layout(mesh, asset.uv_layout)
            except Exception as exc:  # one failing cell must not stop the demo
                row["error"] = str(exc)
                results.append(row)
                continue
            # outside the per-cell catch: a failed write (a full disk) stops the demo, whole or nothing
            glb = write_glb(asset, tmp / "glb" / f"{model}_{method}.glb", command="demo")
            row.update(
                glb=str(out / "glb" / glb.name),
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
    return pack, results
