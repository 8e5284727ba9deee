"""Texture transfer against Blender: metal_tool_chest onto a 2048² atlas, texprep vs Cycles bake.

usage: python benchmarks/bench_transfer.py [--size 2048] [--samples 16] [--model chest] [--venv DIR]

texprep transfers the model (stage bake.transfer: every map, one pass on the GL context). Blender
(the ``bpy`` wheel in its own venv, as benchmarks/bench_fidelity.py installs it; never a test
dependency) imports the source and texprep's output, and Cycles bakes "selected to active" from
the source onto the output's UVs the maps it can bake directly: base colour (DIFFUSE, colour
only), roughness (ROUGHNESS) and the tangent-space normal (NORMAL), at the same size, margin =
texprep's padding. Cycles' maps then replace texprep's in a copy of the output glb (metalness and
occlusion stay texprep's: Cycles has no pass for them), and both glbs are rendered with texprep's
renderer against the source at 6 views (pbr), as `texprep transfer` measures itself. Printed:
the time of each side's bake (texprep: raster + gutters; and its whole run) and SSIM min / mean.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import data_root

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_fidelity import bpy_python  # noqa: E402  (one bpy venv recipe for both benchmarks)

MODELS = {"chest": "models/polyhaven/metal_tool_chest/metal_tool_chest_1k.gltf",
          "helmet": "gltf-reference/DamagedHelmet.glb"}

BLENDER_SCRIPT = r"""
import json, sys, time
import bpy, mathutils
a = json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=a["source"])
sources = [o for o in bpy.context.scene.objects if o.type == "MESH"]
before = set(bpy.context.scene.objects)
bpy.ops.import_scene.gltf(filepath=a["target"])
target = next(o for o in bpy.context.scene.objects if o not in before and o.type == "MESH")
pts = [o.matrix_world @ v.co for o in sources for v in o.data.vertices]
lo = mathutils.Vector([min(p[i] for p in pts) for i in range(3)])
hi = mathutils.Vector([max(p[i] for p in pts) for i in range(3)])
radius = (hi - lo).length / 2
mat = bpy.data.materials.new("bake")
mat.use_nodes = True
target.data.materials.clear()
target.data.materials.append(mat)
node = mat.node_tree.nodes.new("ShaderNodeTexImage")
s = bpy.context.scene
s.render.engine = "CYCLES"
s.cycles.device = "CPU"
s.cycles.samples = a["samples"]
s.render.bake.margin = a["margin"]
s.render.bake.margin_type = "EXTEND"
seconds = {}
for name, kind, colour in (("base", "DIFFUSE", "sRGB"), ("roughness", "ROUGHNESS", "Non-Color"),
                           ("normal", "NORMAL", "Non-Color")):
    img = bpy.data.images.new(name, a["size"], a["size"], alpha=False)
    img.colorspace_settings.name = colour
    node.image = img
    mat.node_tree.nodes.active = node
    bpy.ops.object.select_all(action="DESELECT")
    for o in sources:
        o.select_set(True)
    target.select_set(True)
    bpy.context.view_layer.objects.active = target
    t = time.perf_counter()
    kw = {"pass_filter": {"COLOR"}} if kind == "DIFFUSE" else {}
    bpy.ops.object.bake(type=kind, use_selected_to_active=True, cage_extrusion=0.002 * radius,
                        max_ray_distance=0.01 * radius, margin=a["margin"], **kw)
    seconds[name] = time.perf_counter() - t
    img.filepath_raw = f"{a['out']}/{name}.png"
    img.file_format = "PNG"
    img.save()
print("BAKE_SECONDS", json.dumps(seconds))
"""


def glb_parts(path: Path):
    """(doc without buffers/views, blobs) of a GLB: the model texprep.gltf.encode lays out again."""
    from texprep.gltf.model import Blob, GltfModel
    from texprep.gltf.read import read_document

    doc, bin_chunk = read_document(path)
    views = doc.pop("bufferViews")
    doc.pop("buffers")
    blobs = [Blob(bytes(bin_chunk[v.get("byteOffset", 0): v.get("byteOffset", 0) + v["byteLength"]]), v.get("target"),
                  v.get("byteStride")) for v in views]
    return GltfModel(doc=doc, blobs=blobs)


def with_cycles_maps(ours: Path, baked: Path, out: Path) -> Path:
    """texprep's glb with its base colour, normal and ORM.G (roughness) images from Cycles' bake."""
    from PIL import Image

    from texprep.gltf.encode import encode_glb

    model = glb_parts(ours)
    mat = model.doc["materials"][0]
    pbr = mat["pbrMetallicRoughness"]

    def image_of(info):
        return model.doc["images"][model.doc["textures"][info["index"]]["source"]]

    def put(info, px):
        buf = io.BytesIO()
        Image.fromarray(px).save(buf, format="PNG")
        model.blobs[image_of(info)["bufferView"]] = type(model.blobs[0])(buf.getvalue())
        image_of(info)["mimeType"] = "image/png"

    def load(name):
        return np.asarray(Image.open(baked / f"{name}.png").convert("RGB"))

    put(pbr["baseColorTexture"], load("base"))
    put(mat["normalTexture"], load("normal"))
    orm_view = image_of(pbr["metallicRoughnessTexture"])["bufferView"]
    orm = np.asarray(Image.open(io.BytesIO(bytes(model.blobs[orm_view].data))).convert("RGB")).copy()
    orm[..., 1] = load("roughness")[..., 0]
    put(pbr["metallicRoughnessTexture"], orm)
    out.write_bytes(encode_glb(model))
    return out


def render_ssim(source: Path, variant: Path, work: Path, size: int) -> tuple[float, float]:
    from texprep.render.camera import Camera
    from texprep.render.env import sky_environment
    from texprep.render.job import load_asset
    from texprep.render.scene import RenderOptions, render
    from texprep.transfer.measure import VIEWS, ssim

    env = sky_environment()
    old, new = load_asset(source, work / "old"), load_asset(variant, work / variant.stem)
    vals = []
    for v in VIEWS:
        o = RenderOptions(size=size, camera=Camera.view(v))
        vals.append(ssim(render(old, env, o).image, render(new, env, o).image))
    return min(vals), float(np.mean(vals))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--samples", type=int, default=16, help="Cycles' samples per texel")
    ap.add_argument("--model", default="chest", choices=sorted(MODELS))
    ap.add_argument("--render-size", type=int, default=384)
    ap.add_argument("--venv", default=str(Path.home() / ".cache" / "texprep" / "bpy-venv"))
    a = ap.parse_args()
    data = data_root()
    source = data / MODELS[a.model]
    from texprep.transfer import TransferOptions
    from texprep.transfer.job import transfer_file

    py = bpy_python(Path(a.venv))
    print(f"load average {os.getloadavg()} (2 cores shared with other sessions)")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        ours = work / "texprep.glb"
        t = time.perf_counter()
        summary = transfer_file(source, ours, TransferOptions(size=a.size, measure=False))
        t_all = time.perf_counter() - t
        t_bake = summary["seconds"]["raster"] + summary["seconds"]["gutter"]
        args = {"source": str(source), "target": str(ours), "size": a.size, "samples": a.samples,
                "margin": summary["padding"], "out": str(work)}
        script = work / "bake.py"
        script.write_text(BLENDER_SCRIPT)
        res = subprocess.run([str(py), str(script), "--", json.dumps(args)], capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit(f"Cycles bake failed: {res.stderr[-3000:]}")
        cycles = json.loads(next(ln.split(" ", 1)[1] for ln in res.stdout.splitlines() if ln.startswith("BAKE_SECONDS")))
        theirs = with_cycles_maps(ours, work, work / "cycles.glb")
        s_ours = render_ssim(source, ours, work, a.render_size)
        s_cycles = render_ssim(source, theirs, work, a.render_size)
    t_cycles = sum(cycles.values())
    print(f"{a.model} at {a.size}²: texprep bake {t_bake:.2f} s (raster {summary['seconds']['raster']:.2f} + gutters "
          f"{summary['seconds']['gutter']:.2f}; whole transfer with unwrap and PNGs {t_all:.1f} s, every map)")
    print(f"  Cycles bake {t_cycles:.1f} s ({', '.join(f'{k} {v:.1f}' for k, v in cycles.items())}; {a.samples} spp)"
          f"; ratio {t_cycles / t_bake:.1f}x (target >= 10x)")
    print(f"  pbr SSIM vs the source, 6 views at {a.render_size} px: texprep min {s_ours[0]:.4f} mean {s_ours[1]:.4f}; "
          f"Cycles maps min {s_cycles[0]:.4f} mean {s_cycles[1]:.4f}")


if __name__ == "__main__":
    main()
