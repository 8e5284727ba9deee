"""optimize: a glTF model made web-ready (geometry, LODs, textures, meshopt), as one function.

    model = load_model("in.glb")                   # any glb / gltf (texprep.web.source)
    web, stats = optimize(model, WebOptions())     # a new, laid-out GltfModel + measurements
    write_model(web, "out.glb", command="optimize")

Order: reorder + quantize each primitive, add LOD levels (their indices share the level-0
vertices), re-encode textures, drop views nothing refers to, then compress the views with
meshopt and lay the file out (texprep/web/layout.py).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from texprep.gltf.model import GltfModel
from texprep.web.options import WebOptions


def prune(model: GltfModel) -> None:
    """Drop blobs no accessor or image refers to (in place), renumbering the references."""
    refs: list[dict[str, Any]] = []
    for acc in model.doc.get("accessors", []):
        refs.append(acc)
        sparse = acc.get("sparse")
        if isinstance(sparse, dict):
            refs += [sparse.get("indices", {}), sparse.get("values", {})]
    refs += model.doc.get("images", [])
    used = sorted({r["bufferView"] for r in refs if isinstance(r.get("bufferView"), int)})
    new = {old: i for i, old in enumerate(used)}
    model.blobs = [model.blobs[i] for i in used]
    for r in refs:
        if isinstance(r.get("bufferView"), int):
            r["bufferView"] = new[r["bufferView"]]


def optimize(model: GltfModel, options: WebOptions | None = None) -> tuple[GltfModel, dict[str, Any]]:
    """The web version of ``model`` (left as it was) and what each step did and measured."""
    from texprep.web.geometry import optimize_geometry
    from texprep.web.layout import lay_out, streams
    from texprep.web.textures import optimize_textures

    options = options or WebOptions()
    model = GltfModel(doc=copy.deepcopy(model.doc), blobs=list(model.blobs), stats=dict(model.stats))
    before = sum(b.nbytes for b in model.blobs)
    seconds: dict[str, float] = {}
    t = time.perf_counter()
    geo = optimize_geometry(model, reorder=options.reorder, quantize=options.quantize,
                            simplify_error=options.simplify_error, position_bits=options.position_bits)
    seconds["geometry"] = time.perf_counter() - t
    lods: list[dict[str, Any]] = []
    if options.lod:
        from texprep.web.lod import add_lods

        t = time.perf_counter()
        lods = add_lods(model, options.lod)
        seconds["lod"] = time.perf_counter() - t
    t = time.perf_counter()
    tex = optimize_textures(model, options.textures, options.quality, options.normal_quality, options.max_texture)
    seconds["textures"] = time.perf_counter() - t
    prune(model)
    t = time.perf_counter()
    compressed = streams(model, options.filters) if options.meshopt else {}
    laid = lay_out(model, compressed, options.fallback)
    seconds["meshopt"] = time.perf_counter() - t
    geometry_bytes = sum(b.nbytes for i, b in enumerate(model.blobs)
                         if not any(im.get("bufferView") == i for im in model.doc.get("images", [])))
    stats = {
        "bytes_in_views": before,
        "bytes_after": sum(b.nbytes for b in laid.blobs),
        "geometry": {**dataclasses.asdict(geo), "octahedral_max_deg": model.stats.get("octahedral_max_deg", 0.0)},
        "geometry_bytes": {"plain": geometry_bytes,
                           "compressed": geometry_bytes - sum(model.blobs[i].nbytes - len(s.data)
                                                              for i, s in compressed.items())},
        "textures": [dataclasses.asdict(s) for s in tex],
        "lod": lods,
        "seconds": seconds,
        "extensions": laid.doc.get("extensionsUsed", []),
    }
    return laid, stats


WORKER_MODULE = "texprep.web.worker"  # what an isolated child imports while the parent reads


@contextlib.contextmanager
def worker(isolate: bool = True, timeout: float | None = None) -> Iterator[Any]:
    """A texprep.isolate.Child started now (its start-up beside the caller's reading or
    gathering), None when ``isolate`` is off; ``run_optimize`` makes its one call."""
    if not isolate:
        yield None
        return
    from texprep.isolate import Child

    with Child(WORKER_MODULE, timeout=timeout) as child:
        yield child


def run_optimize(child: Any, model: GltfModel, options: WebOptions, label: str) -> tuple[GltfModel, dict[str, Any]]:
    """``optimize`` in ``child`` (meshoptimizer's encoders and simplifier, Pillow's codecs: a
    crash or hang there is one NativeCrash naming ``label``), or here when ``child`` is None."""
    if child is None:
        return optimize(model, options)
    return child.call(optimize, model, options, label=f"web output of {label!r}")


def optimize_file(src: str | Path, out: str | Path, options: WebOptions | None = None, *,
                  overwrite: bool = False, isolate: bool = True, timeout: float | None = None) -> dict[str, Any]:
    """Read ``src`` (any .glb/.gltf), write its web version to ``out`` (.glb); return the summary.

    ``isolate``: the optimizing runs in a child process (texprep.isolate) bounded by ``timeout``
    seconds (None: texprep.isolate.child_timeout())."""
    from texprep.errors import InputError
    from texprep.gltf import write_model
    from texprep.ownership import check_output_file
    from texprep.web.source import load_model

    src, out = Path(src), Path(out)
    if out.suffix.lower() != ".glb":
        raise InputError("output must be a .glb file", out)
    check_output_file(out, "optimize", inputs=[src], overwrite=overwrite)
    t = time.perf_counter()
    with worker(isolate, timeout) as child:
        web, stats = run_optimize(child, load_model(src), options or WebOptions(), src.name)
    write_model(web, out, command="optimize")
    stats["seconds"]["total"] = time.perf_counter() - t
    size_in, size_out = src.stat().st_size, out.stat().st_size
    if src.suffix.lower() != ".glb":  # a .gltf's buffers and images are files of their own
        size_in += stats["bytes_in_views"]
    stats.update(input=str(src), output=str(out), bytes_in=size_in, bytes_out=size_out)
    g = stats["geometry"]
    stats["line"] = (f"{src.name} ({size_in / 1e6:.2f} MB) -> {out.name} ({size_out / 1e6:.2f} MB, "
                     f"{size_out / max(size_in, 1):.0%}): {g['triangles']:,} triangles, "
                     f"{len(stats['textures'])} textures re-encoded, {', '.join(stats['extensions']) or 'no extensions'}")
    return stats
