"""Fidelity against a path tracer: DamagedHelmet and metal_tool_chest under venice_sunset_1k.hdr,
texprep (the file's own AO, and with geometry AO baked by texprep transfer) vs Cycles.

usage: python benchmarks/bench_fidelity.py [--size 512] [--samples 64] [--models helmet,chest] [--supersample 4] [--venv DIR]

Installs the ``bpy`` wheel (Blender as a module, with numpy<2) into its own venv (default
~/.cache/texprep/bpy-venv; never a test dependency), renders the same camera in Cycles and
prints SSIM and PSNR of texprep's frame against it (target SSIM >= 0.9), SSIM and mean absolute
difference on the object's own pixels (background masked by texprep's coverage; target 0.95),
plus both timings; each for texprep's default frame and for ``--supersample K --samples 0
--reflections`` (docs/render.md, "Supersampling" and "Reflections").
Both sides use the "Standard" view (no tone curve: texprep with tonemap off), no extra light.
Conventions matched: glTF Y-up is Blender's Z-up with (x, y, z) -> (x, -z, y); texprep's
equirect lookup, u = atan2(z, x) / 2pi + 1/2, is Cycles' 1/2 - atan2(y_b, x_b) / 2pi unrotated; the camera's vertical fov and the
asset's unit-sphere framing are rebuilt in Blender from the imported bounds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from timing import data_root

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # measure this checkout's texprep, not whichever one is installed

BLENDER_SCRIPT = r"""
import json, math, sys, time
import bpy, mathutils
a = json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=a["model"])
objs = [o for o in bpy.context.scene.objects if o.type == "MESH"]
pts = [o.matrix_world @ mathutils.Vector(c) for o in objs for c in o.bound_box]
lo = mathutils.Vector([min(p[i] for p in pts) for i in range(3)])
hi = mathutils.Vector([max(p[i] for p in pts) for i in range(3)])
centre = (lo + hi) / 2
verts = [o.matrix_world @ v.co for o in objs for v in o.data.vertices]
radius = max((v - centre).length for v in verts)
ex, ey, ez = a["eye"]  # texprep's eye in unit-sphere glTF coordinates
eye = centre + mathutils.Vector((ex, -ez, ey)) * radius
cam_data = bpy.data.cameras.new("cam")
cam_data.sensor_fit = "VERTICAL"
cam_data.angle = math.radians(a["fov"])
cam = bpy.data.objects.new("cam", cam_data)
bpy.context.scene.collection.objects.link(cam)
cam.location = eye
cam.rotation_euler = (centre - eye).to_track_quat("-Z", "Y").to_euler()
bpy.context.scene.camera = cam
world = bpy.data.worlds.new("w")
bpy.context.scene.world = world
world.use_nodes = True
nt = world.node_tree
env = nt.nodes.new("ShaderNodeTexEnvironment")
env.image = bpy.data.images.load(a["env"])
nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])
s = bpy.context.scene
s.render.engine = "CYCLES"
s.cycles.device = "CPU"
s.cycles.samples = a["samples"]
s.cycles.use_denoising = True
s.render.resolution_x = s.render.resolution_y = a["size"]
s.render.resolution_percentage = 100
s.view_settings.view_transform = "Standard"
s.view_settings.look = "None"
s.render.image_settings.file_format = "PNG"
s.render.filepath = a["out"]
t = time.perf_counter()
bpy.ops.render.render(write_still=True)
print("CYCLES_SECONDS", time.perf_counter() - t)
"""


def bpy_python(venv: Path) -> Path:
    py = venv / "bin" / "python"
    ok = py.exists() and subprocess.run([str(py), "-c", "import bpy"], capture_output=True).returncode == 0
    if not ok:
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(py), "-m", "pip", "install", "-q", "bpy>=4.2,<4.5", "numpy<2"], check=True)
    return py


def ssim(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean SSIM over the RGB channels (Wang et al. 2004: Gaussian window sigma 1.5, K = 0.01, 0.03),
    over the pixels of ``mask`` when given (the object alone)."""
    from texprep.transfer.measure import ssim as texprep_ssim

    return texprep_ssim(a, b, mask)


MODELS = {"helmet": "gltf-reference/DamagedHelmet.glb",
          "chest": "models/polyhaven/metal_tool_chest/metal_tool_chest_1k.gltf"}


def object_mask(asset, cam, size: int) -> np.ndarray:
    """The asset's own pixels from ``cam`` (texprep's coverage; the background is masked out)."""
    from texprep.transfer.measure import screen_texels

    return screen_texels(asset.mesh, np.ones((1, 1), np.float32), cam, size)[1]


def with_baked_ao(model: Path, work: Path, rays: int) -> Path:
    """``model`` transferred onto an atlas with its geometry AO baked into the occlusion."""
    from texprep.transfer import TransferOptions
    from texprep.transfer.job import transfer_file

    out = work / f"{model.stem}_ao.glb"
    transfer_file(model, out, TransferOptions(bake_ao=True, ao_rays=rays, measure=False))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--models", default="helmet,chest", help=f"comma-separated: {', '.join(MODELS)}")
    ap.add_argument("--ao-rays", type=int, default=64, help="the baked-AO variant's directions per hemisphere")
    ap.add_argument("--supersample", type=int, default=4, help="K of the second setting (K x K samples a pixel)")
    ap.add_argument("--venv", default=str(Path.home() / ".cache" / "texprep" / "bpy-venv"))
    a = ap.parse_args()
    data = data_root()
    envp = data / "envmaps" / "venice_sunset_1k.hdr"
    from PIL import Image

    from texprep.render.camera import Camera
    from texprep.render.env import load_environment
    from texprep.render.job import load_asset
    from texprep.render.scene import Light, RenderOptions, render

    cam = Camera.view("front")
    py = bpy_python(Path(a.venv))
    print(f"load average {os.getloadavg()}")
    base = RenderOptions(size=a.size, camera=cam, light=Light(intensity=0.0), tonemap=False)
    # texprep's default frame, and the one that spends more to come nearer a path tracer:
    # K x K shaded samples a pixel (MSAA off: every sample shaded) and screen-space reflections
    settings = {"default": base,
                f"supersample {a.supersample} + reflections": replace(base, samples=0, supersample=a.supersample,
                                                                      reflections=True)}
    for name in a.models.split(","):
        model = data / MODELS[name]
        with tempfile.TemporaryDirectory() as work:
            env = load_environment(envp)
            variants = {"material AO": model, "baked AO": with_baked_ao(model, Path(work), a.ao_rays)}
            frames, times = {}, {}
            for label, path in variants.items():
                asset = load_asset(path, Path(work) / label.replace(" ", "_"))
                for sname, opts in settings.items():
                    render(asset, env, opts, cache_dir=Path(work) / "ibl")
                    t = time.perf_counter()
                    frames[label, sname] = render(asset, env, opts, cache_dir=Path(work) / "ibl").image
                    times.setdefault(sname, time.perf_counter() - t)
                if label == "material AO":
                    mask = object_mask(asset, cam, a.size)
            out = Path(work) / "cycles.png"
            script = Path(work) / "scene.py"
            script.write_text(BLENDER_SCRIPT)
            args = {"model": str(model), "env": str(envp), "eye": list(map(float, cam.eye())), "fov": cam.fov,
                    "size": a.size, "samples": a.samples, "out": str(out)}
            res = subprocess.run([str(py), str(script), "--", json.dumps(args)], capture_output=True, text=True)
            if res.returncode != 0:
                sys.exit(f"Cycles failed: {res.stderr[-2000:]}")
            t_cycles = float(next(ln.split()[1] for ln in res.stdout.splitlines() if ln.startswith("CYCLES_SECONDS")))
            theirs = np.asarray(Image.open(out).convert("RGB"))
            side = Path(tempfile.gettempdir()) / f"texprep_vs_cycles_{name}.png"
            Image.fromarray(np.hstack([*frames.values(), theirs])).save(side)
        print(f"{name}: Cycles ({a.samples} spp, denoised) {t_cycles:.1f} s; side by side: {side}")
        for sname, t_ours in times.items():
            print(f"  texprep {sname}: {t_ours:.3f} s a frame, {t_cycles / t_ours:.0f}x faster")
        for (label, sname), ours in frames.items():
            mse = float(np.mean((ours.astype(float) - theirs.astype(float)) ** 2))
            psnr = 10 * np.log10(255 ** 2 / mse) if mse > 0 else float("inf")
            mad = np.abs(ours.astype(float) - theirs.astype(float)).mean(-1) / 255
            print(f"  {label:12s} {sname:28s} frame SSIM {ssim(ours, theirs):.4f} (target 0.9), PSNR {psnr:.2f} dB, "
                  f"MAD {mad.mean():.4f}; object SSIM {ssim(ours, theirs, mask):.4f} (target 0.95), "
                  f"object MAD {mad[mask].mean():.4f} ({int(mask.sum())} px)")


if __name__ == "__main__":
    main()
