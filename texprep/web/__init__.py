"""Web-ready glTF: meshopt geometry, KHR_mesh_quantization, WebP/AVIF textures, MSFT_lod levels.

    from texprep.web import WebOptions, optimize_file
    optimize_file("in.glb", "out.glb", WebOptions(textures="webp", lod=(0.5, 0.25)))

Modules: options (WebOptions), source (any glb/gltf -> GltfModel), geometry (reorder + quantize),
lod (simplified levels), textures (re-encode), meshopt (codec wrappers), layout (streams + buffers),
decode (what the reader uses), optimize (the one-shot function). docs/web.md.
"""

from texprep.web.optimize import optimize, optimize_file
from texprep.web.options import WebOptions

__all__ = ["WebOptions", "optimize", "optimize_file"]
