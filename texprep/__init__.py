"""texprep: turn raw PBR texture packs and 3D models into render-ready, measured glTF assets."""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

# submodules load on first use: `import texprep` stays fast and imports no numpy (texprep.process)
_LAZY = {
    "Asset": "texprep.types",
    "MaterialPack": "texprep.types",
    "Mesh": "texprep.types",
    "TextureMap": "texprep.types",
    "UVLayout": "texprep.types",
    "load_pack": "texprep.ingest",
    "ingest_pack": "texprep.ingest",
    "load_mesh": "texprep.geometry.io",
    "unwrap": "texprep.unwrap_job",  # the stage list uv.METHOD -> tangents
    "bake": "texprep.bake_job",  # uv.METHOD -> subdivide -> displace -> tangents -> weld
    "compute_tangents": "texprep.geometry.tangents",
    "measure": "texprep.metrics.distortion",
    "best_projection": "texprep.select",
    "run_report": "texprep.report",
    "write_glb": "texprep.gltf",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'texprep' has no attribute {name!r}")


__all__ = ["__version__", *_LAZY]
