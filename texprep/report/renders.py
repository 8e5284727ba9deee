"""Report renders: per model and method a pbr and a checker picture and the screen-space figures.

``draw_renders`` renders each measured cell's unwrapped mesh (texprep.render, one view, small)
and measures its distortion as that camera sees it (texprep.render.screen_metrics). Without
EGL the report is still written: the renders are skipped and ``report["renders"]["note"]``
says why, in one line.
"""

from __future__ import annotations

import io
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

RENDER_MODES = ("pbr", "checker")
DEFAULT_SIZE = 384
DEFAULT_VIEW = "three-quarter"


def _png(image: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(image)).save(buf, format="PNG")
    return buf.getvalue()


def _mesh(measured, name: str):
    """The cell's unwrapped mesh, with normals welded across UV seams (no shading creases)."""
    from texprep.geometry.normals import smooth_normals
    from texprep.types import Mesh

    ids = measured.position_ids
    if ids is None:
        _, ids = np.unique(np.round(measured.positions, 9), axis=0, return_inverse=True)
    ids = np.asarray(ids).ravel()
    welded = np.zeros((int(ids.max()) + 1, 3))
    welded[ids] = measured.positions
    normals = smooth_normals(welded, ids[measured.indices])[ids]
    return Mesh(measured.positions, measured.indices, normals=normals, uvs=measured.uv, name=name)


def draw_renders(run, *, env=None, size: int = DEFAULT_SIZE, view: str = DEFAULT_VIEW, material=None,
                 cache_dir=None, progress: Callable[[int, int, str], None] | None = None) -> dict[str, bytes]:
    """Render every measured cell of ``run``: fills each cell's "renders" and "screen_metrics"
    and report["renders"] in place; returns the PNGs by report-relative name.

    ``material``: the pack the pbr frames wear (a MaterialPack), else the report's pack read from
    its path (``options.pack.path``), else none.
    ``env``: an Environment, a map's path, or None for the generated sky. A missing or corrupt ``env`` is an InputError (the
    user's file); no EGL is a note, not an error.
    """
    from texprep.errors import InputError
    from texprep.render import gl
    from texprep.render.camera import Camera
    from texprep.render.env import Environment
    from texprep.render.job import environment

    say = progress or (lambda _d, _t, _w: None)
    report = run.report
    info: dict[str, Any] = {"view": view, "size": size, "modes": list(RENDER_MODES),
                            "environment": None, "renderer": None, "note": None}
    report["renders"] = info
    try:
        gl.context()
    except InputError as exc:  # no EGL: the report is still written, with a note
        info["note"] = f"renders skipped: {exc.message}"
        return {}
    environ = env if isinstance(env, Environment) else environment(env)
    info["environment"] = environ.name
    info["renderer"] = gl.renderer()
    camera = Camera.view(view)
    out: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="texprep-report-pack-") as work:
        if material is None:
            material = _material((report.get("options") or {}).get("pack"), Path(work))
        info["material"] = material.name if material is not None else None
        _draw_cells(run, environ, material, camera, size, view, cache_dir, say, out)
    say(len(run.cells), len(run.cells), "renders done")
    return out


def _material(pack: dict[str, Any] | None, workdir: Path):
    """The report's pack as a material for the pbr frames (they drew a white model though the report
    names a pack: issue 22); None without a pack. Its maps must outlive the frames (``workdir``)."""
    if not pack or not pack.get("path"):
        return None
    from texprep.unwrap_job import resolve_pack

    return resolve_pack(pack["path"], workdir)


def _draw_cells(run, environ, material, camera, size: int, view: str, cache_dir, say, out: dict[str, bytes]) -> None:
    from texprep.render.job import screen_figures
    from texprep.render.scene import RenderOptions, render
    from texprep.report.best import error_text
    from texprep.types import Asset

    report = run.report
    total, done = len(run.cells), 0
    for row in report["models"]:
        for cell in row["cells"]:
            measured = run.cells.get((row["id"], cell["method"]))
            if measured is None:
                continue
            say(done, total, f"rendering {row['name']} / {cell['method']}")
            stem = f"images/{row['id']}__{cell['method']}"
            try:
                # UVs are in tiles of the pack's texture: the pbr frame shows it as the glb would
                asset = Asset(_mesh(measured, row["name"]), material=material, meta={"model": row["path"] or row["name"]})
                names = {}
                for mode in RENDER_MODES:
                    frame = render(asset, environ, RenderOptions(mode=mode, size=size, camera=camera),
                                   cache_dir=cache_dir)
                    names[mode] = f"{stem}_{mode}.png"
                    out[names[mode]] = _png(frame.image)
                cell["renders"] = {**names, "view": view}
                cell["screen_metrics"] = {view: screen_figures(asset, camera, size)}
            except Exception as exc:  # one cell that cannot be drawn must not lose the report
                for mode in RENDER_MODES:
                    out.pop(f"{stem}_{mode}.png", None)
                cell["renders"] = {"error": error_text(exc)}
            done += 1

