"""Web-ready glTF: meshopt geometry, KHR_mesh_quantization, WebP/AVIF textures, MSFT_lod levels.

    from texprep.web import WebOptions, optimize_file
    optimize_file("in.glb", "out.glb", WebOptions(textures="webp", lod=(0.5, 0.25)))

Modules: options (WebOptions), source (any glb/gltf -> GltfModel), geometry (weld, simplify,
reorder, quantize), uvplan (which UV sets quantize how), lod (simplified levels), hausdorff (their
error), textures (re-encode), meshopt (codec wrappers), layout (streams + buffers), decode (what the
reader uses), run (optimize, optimize_file: the one-shot functions). docs/web.md.
"""

from typing import Any

_LAZY = {"WebOptions": "texprep.web.options", "optimize": "texprep.web.run",
         "optimize_file": "texprep.web.run"}


def __getattr__(name: str) -> Any:  # lazy: the stage registry imports options at start-up
    if name not in _LAZY:
        raise AttributeError(f"module 'texprep.web' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_LAZY[name]), name)


__all__ = ["WebOptions", "optimize", "optimize_file"]
