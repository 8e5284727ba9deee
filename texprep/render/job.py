"""``texprep render`` as a stage list (``load -> render``, texprep.stages.render composes the
frames) plus its summary; and the pieces the stage draws with (file materials, environment,
turntable frames, screen figures)."""

from __future__ import annotations

import os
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


def stage_options(options: RenderOptions, output: Path, *, env: str | Path | None = None, turntable: int = 0,
                  metrics: bool = False, view: str = "three-quarter") -> Any:
    """The ``render`` stage's options that draw what ``options`` says into ``output`` (one view,
    one mode; the camera's numbers override the named ``view``'s)."""
    from texprep.registry import get
    from texprep.unwrap_job import literal

    fixed = RenderOptions(mode=options.mode, size=options.size, camera=options.camera, light=options.light,
                          exposure=options.exposure, samples=options.samples, supersample=options.supersample,
                          reflections=options.reflections)
    if fixed != options:  # the rest (tonemap, factors, background) are not the command's to change
        raise ValueError("render_file takes mode, size, camera, light, exposure, samples, supersample and "
                         "reflections of RenderOptions")
    cam, light = options.camera, options.light
    return get("render").options(
        views=(view,), modes=(options.mode,), size=options.size, env=None if env is None else Path(env),
        file=literal(output.name), metrics=metrics, azimuth=cam.azimuth, elevation=cam.elevation,
        distance=cam.distance, fov=cam.fov, light_dir=tuple(light.direction), light_color=tuple(light.color),
        light_intensity=light.intensity, exposure=options.exposure, samples=options.samples,
        supersample=options.supersample, reflections=options.reflections, turntable=turntable)


def render_stages(model: str | Path, render_options: Any) -> list:
    """The stage list of ``texprep render``: ``load -> render``."""
    from texprep import registry

    return [registry.make("load", path=Path(model)), registry.make("render", render_options)]


def render_file(model: str | Path, output: str | Path, options: RenderOptions, *, env: str | Path | None = None,
                turntable: int = 0, overwrite: bool = False, cache_dir=None, metrics: bool = False,
                view: str = "three-quarter") -> dict[str, Any]:
    """Render ``model`` to ``output`` (a .png; a turntable writes OUTPUT_000.png ... and OUTPUT.webp):
    ``render_stages`` through registry.run; returns the summary (``--json``).

    ``cache_dir``: the run's cache (the IBL under ``cache_dir/ibl``); None: the user's cache
    (texprep.render.env.default_cache_dir). An existing output is replaced only when texprep's
    stamp proves it a render's, unedited, or with ``overwrite``; never an input.
    """
    from texprep import registry
    from texprep.context import RunContext
    from texprep.ownership import check_output_file, sha256_file
    from texprep.render.env import default_cache_dir

    output, turntable = Path(output), check_turntable(turntable)
    if output.suffix.lower() != ".png":
        raise InputError("output must end in .png", output)
    opts = stage_options(options, output, env=env, turntable=turntable, metrics=metrics, view=view)
    stages = render_stages(model, opts)
    ctx = RunContext(out_dir=output.parent, overwrite=overwrite, label=Path(model).name,
                     cache_dir=Path(cache_dir) if cache_dir is not None else default_cache_dir().parent)
    targets = list(stages[-1].outputs(ctx))
    owned = {}
    for t in targets:  # the command's wording first; then a proven render of ours is the run's to replace
        check_output_file(t, "render", inputs=registry.stage_inputs(stages), overwrite=overwrite)
        if not overwrite and t.is_file():
            owned[os.path.abspath(t)] = sha256_file(t)
    asset = registry.run(stages, None, ctx, owned=owned)
    return summary(asset, opts, targets)


def summary(asset: Asset, opts: Any, targets: list[Path]) -> dict[str, Any]:
    """``texprep render --json``: what was written, how, and the view's screen-space figures."""
    cam = opts.camera(opts.views[0])
    info = asset.render
    out: dict[str, Any] = {"outputs": [str(t) for t in targets], "mode": opts.modes[0], "size": opts.size,
                           "camera": {"azimuth": cam.azimuth, "elevation": cam.elevation,
                                      "distance": float(np.linalg.norm(cam.eye())), "fov": cam.fov},
                           "environment": info.environment, "renderer": info.renderer}
    figures = asset.metrics.screen.get(opts.views[0])
    if figures is not None:
        out["screen_metrics"] = figures
    out["line"] = f"wrote {targets[0]}" + (f" and {len(targets) - 1} more frames" if len(targets) > 1 else "")
    return out
