"""Render a model file or an Asset to PNGs: what ``texprep render`` and the ``render`` stage run."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from texprep.errors import InputError
from texprep.render.camera import Camera
from texprep.render.env import Environment, load_environment, sky_environment
from texprep.render.scene import Frame, RenderOptions, render
from texprep.render.sheet import PNG_LEVEL
from texprep.types import Asset, Source


def load_asset(model: str | Path, workdir: str | Path) -> Asset:
    """A model file's mesh, with its own glTF materials (maps copied into ``workdir``)."""
    from texprep.geometry.io import load_mesh

    return with_file_materials(Asset(load_mesh(model), source=Source(str(model))), workdir)


def with_file_materials(asset: Asset, workdir: str | Path) -> Asset:
    """``asset`` with its model file's own glTF materials, as ``texprep render`` draws the file:
    each primitive with its own material for a multi-material glTF, else the file's one material
    (maps copied into ``workdir``, which must outlive the frames). Unchanged when the model is not
    a glTF, a material is attached already (a pack), or a projection replaced the file's UVs."""
    from texprep.gltf.source_material import read_source_material
    from texprep.render.materials import primitive_materials, with_uv1
    from texprep.transfer.ao import AO_ROLE

    model = asset.source.model
    if model is None or Path(model).suffix.lower() not in (".gltf", ".glb") or not Path(model).is_file():
        return asset
    if asset.material is not None or asset.parts:
        return asset
    if asset.uv_layout is not None and asset.uv_layout.method != "as-is":
        return asset  # new UVs: the file's textures no longer fit them
    mesh = asset.mesh
    found_parts = primitive_materials(model, workdir)
    if found_parts is not None:  # several materials: each primitive drawn with its own
        parts, uvs = found_parts
        if sum(p.n_faces for p in parts) != mesh.n_faces:
            return asset  # not the file's faces any more
        if mesh.uvs is None and len(uvs) == mesh.n_vertices:  # textured parts beside untextured ones
            mesh = mesh.replace(uvs=uvs)
        first = next((p.material for p in parts if p.material is not None), None)
        return asset.replace(mesh=mesh, material=first, parts=tuple(parts))
    found = read_source_material(model, workdir, own_uvs=True)
    pack = found.pack if found is not None else None
    if pack is not None and AO_ROLE in pack.maps:  # a baked AO reads TEXCOORD_1: the mesh needs it
        mesh = with_uv1(mesh, model)
    return asset.replace(mesh=mesh, material=pack) if pack is not None else asset


def environment(env: str | Path | None) -> Environment:
    """``env`` loaded, or the generated sky when None."""
    return sky_environment() if env is None else load_environment(env)


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an (H, W, 3|4) uint8 picture through texprep.atomic (whole or not at all)."""
    from PIL import Image

    from texprep.atomic import atomic_path

    with atomic_path(path) as tmp:
        Image.fromarray(np.asarray(image)).save(tmp, format="PNG", compress_level=PNG_LEVEL)
    return Path(path)


def write_webp(path: str | Path, images: list[np.ndarray], fps: float = 12.0) -> Path:
    """An animated, lossless WebP of the frames (a turntable), through texprep.atomic."""
    from PIL import Image

    from texprep.atomic import atomic_path

    pics = [Image.fromarray(np.asarray(i)) for i in images]
    with atomic_path(path) as tmp:
        pics[0].save(tmp, format="WEBP", save_all=True, append_images=pics[1:], duration=int(1000 / fps),
                     loop=0, lossless=True)
    return Path(path)


MAX_TURNTABLE = 720  # frames: one every half degree


def check_turntable(turntable: object) -> int:
    """``turntable`` as a frame count, refused before anything is built (issue 22, B10)."""
    if isinstance(turntable, bool) or not isinstance(turntable, int) or not 0 <= turntable <= MAX_TURNTABLE:
        raise InputError(f"turntable must be a whole number of frames in [0, {MAX_TURNTABLE}], got {turntable}")
    return turntable


def frames(asset: Asset, env: Environment | None, options: RenderOptions, turntable: int = 0, *,
           cache_dir=None) -> list[Frame]:
    """One frame, or ``turntable`` frames at even azimuth steps from the camera's."""
    check_turntable(turntable)
    if not turntable:
        return [render(asset, env, options, cache_dir=cache_dir)]
    from dataclasses import replace

    cam = options.camera
    out = []
    for i in range(turntable):
        c = Camera(cam.azimuth + 360.0 * i / turntable, cam.elevation, cam.distance, cam.fov)
        out.append(render(asset, env, replace(options, camera=c), cache_dir=cache_dir))
    return out


def screen_figures(asset: Asset, camera: Camera, size: int) -> dict[str, Any]:
    """The screen-space distortion of one view (texprep.render.screen_metrics)."""
    from texprep.render import screen_metrics

    res = asset.material.resolution[1] if asset.material is not None and asset.material.resolution[1] else None
    return screen_metrics.summarize(screen_metrics.sample(asset.mesh, camera, min(size, 1024)), res)


def render_file(model: str | Path, output: str | Path, options: RenderOptions, *, env: str | Path | None = None,
                turntable: int = 0, overwrite: bool = False, cache_dir=None, metrics: bool = False) -> dict[str, Any]:
    """Render ``model`` to ``output`` (a .png; a turntable writes OUTPUT_000.png ... and OUTPUT.webp)."""
    from texprep.ownership import check_output_file
    from texprep.render import gl

    output, turntable = Path(output), check_turntable(turntable)
    if output.suffix.lower() != ".png":
        raise InputError("output must end in .png", output)
    inputs = [model] + ([env] if env is not None else [])
    targets = [output] if not turntable else [output.with_name(f"{output.stem}_{i:03d}.png") for i in range(turntable)]
    webp = output.with_suffix(".webp") if turntable else None
    for t in targets + ([webp] if webp else []):
        check_output_file(t, "render", inputs=inputs, overwrite=overwrite)
    environ = environment(env) if options.mode == "pbr" else None
    gl.context()
    with tempfile.TemporaryDirectory(prefix="texprep-render-") as work:
        asset = load_asset(model, work)
        if options.mode == "checker" and asset.mesh.uvs is None:
            raise InputError("the model has no UVs: a checker view needs them", model)
        shots = frames(asset, environ, options, turntable, cache_dir=cache_dir)
        figures = screen_figures(asset, options.camera, options.size) if metrics and asset.mesh.uvs is not None else None
    from texprep.render.output import write_frames

    write_frames(targets, [f.image for f in shots], webp)  # one output: whole or not at all, stamped
    if webp is not None:
        targets.append(webp)
    summary: dict[str, Any] = {"outputs": [str(t) for t in targets], "mode": options.mode, "size": options.size,
                               "camera": {"azimuth": options.camera.azimuth, "elevation": options.camera.elevation,
                                          "distance": float(np.linalg.norm(options.camera.eye())),
                                          "fov": options.camera.fov},
                               "environment": environ.name if environ is not None else None, "renderer": gl.renderer()}
    if figures is not None:
        summary["screen_metrics"] = figures
    summary["line"] = f"wrote {targets[0]}" + (f" and {len(targets) - 1} more frames" if len(targets) > 1 else "")
    return summary
