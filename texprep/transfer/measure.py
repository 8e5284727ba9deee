"""The error of a transfer, measured with texprep's own renderer: the source and the output
drawn from 6 views in pbr and normals modes, SSIM (Wang et al. 2004) and mean absolute
difference per view, the same difference on the seam band alone (pixels showing texels within
SEAM_TEXELS of a chart border of the new atlas), and the texel-density spread p95 / p5 before
and after (docs/transfer.md, "Measured error")."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

VIEWS = ("front", "back", "left", "right", "top", "bottom")
MODES = ("pbr", "normals")
SEAM_TEXELS = 2


def ssim(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean SSIM over RGB (Gaussian window sigma 1.5, K = 0.01, 0.03), over ``mask`` if given."""
    from scipy.ndimage import gaussian_filter

    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    out = []
    for ch in range(3):
        x, y = a[..., ch].astype(float), b[..., ch].astype(float)
        mx, my = gaussian_filter(x, 1.5), gaussian_filter(y, 1.5)
        vx = gaussian_filter(x * x, 1.5) - mx * mx
        vy = gaussian_filter(y * y, 1.5) - my * my
        cov = gaussian_filter(x * y, 1.5) - mx * my
        s = (2 * mx * my + c1) * (2 * cov + c2) / ((mx * mx + my * my + c1) * (vx + vy + c2))
        out.append(s[mask].mean() if mask is not None and mask.any() else s.mean())
    return float(np.mean(out))


def mean_abs(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean |a - b| over RGB in [0, 1] units (over ``mask`` if given; 0 for an empty mask)."""
    d = np.abs(a.astype(float) - b.astype(float)).mean(-1) / 255.0
    if mask is not None:
        return float(d[mask].mean()) if mask.any() else 0.0
    return float(d.mean())


def seam_band(covered: np.ndarray, texels: int = SEAM_TEXELS) -> np.ndarray:
    """Covered texels within ``texels`` of an uncovered one (a chart border)."""
    from scipy.ndimage import distance_transform_edt

    return covered & (distance_transform_edt(covered) <= texels)


def screen_mask(mesh, texel_mask: np.ndarray, camera, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(mask pixels, object pixels) of a boolean ``texel_mask`` (row 0 = v = 1) seen on ``mesh``."""
    value, covered = screen_texels(mesh, texel_mask.astype(np.float32), camera, size)
    return value > 0.5, covered


def screen_texels(mesh, texels: np.ndarray, camera, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(value per pixel, object pixels): a [0, 1] texel map (row 0 = v = 1) seen on ``mesh``
    from ``camera`` (nearest texel, no multisampling, depth tested)."""
    import moderngl

    from texprep.render import gl
    from texprep.render.scene import mesh_buffers, vertex_layout, vertex_names

    ctx = gl.context()
    _, vbo, ibo = mesh_buffers(mesh)
    prog = gl.program("mesh.vert", "texel_mask.frag")
    view, proj = camera.matrices()
    prog["mvp"].write((proj @ view).astype(np.float32).T.tobytes())
    px = np.ascontiguousarray(np.clip(texels[::-1], 0, 1).astype(np.float32))
    objs = []
    try:
        tex = ctx.texture(px.shape[::-1], 1, px.tobytes(), dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        color, depth = ctx.renderbuffer((size, size), 4, dtype="f4"), ctx.depth_renderbuffer((size, size))
        fbo = ctx.framebuffer([color], depth)
        vao = ctx.vertex_array(prog, [(vbo, vertex_layout(prog), *vertex_names(prog))], index_buffer=ibo,
                               index_element_size=4)
        objs = [tex, color, depth, fbo, vao]
        tex.use(0)
        prog["mask"].value = 0
        fbo.use()
        fbo.clear(0, 0, 0, 0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        vao.render(moderngl.TRIANGLES)
        img = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(size, size, 4)[::-1]
    finally:
        ctx.disable(moderngl.DEPTH_TEST)
        for o in reversed(objs):
            o.release()
    return img[..., 0].copy(), img[..., 1] > 0.5


def density_spread(dens: np.ndarray, area: np.ndarray) -> dict[str, float]:
    from texprep.transfer.layout import weighted_percentile

    p5, p50, p95 = (weighted_percentile(dens, area, q) for q in (5, 50, 95))
    return {"p5": p5, "median": p50, "p95": p95, "spread": p95 / p5 if p5 > 0 else float("inf")}


def densities(src, baked) -> dict[str, Any]:
    from texprep.transfer.layout import face_areas, source_density, texel_density, uv_areas

    before, a3 = source_density(src)
    m = baked.mesh
    after = texel_density(face_areas(m.positions, m.indices), uv_areas(m.uvs, m.indices) * baked.size ** 2)
    return {"before": density_spread(before, a3), "after": density_spread(after, a3)}


def compare(model: Path, out: Path, baked, src, covered: np.ndarray, *, size: int = 384, cache_dir: Path | None = None,
            views: tuple[str, ...] = VIEWS) -> dict[str, Any]:
    """Render ``model`` and ``out`` alike and compare them (see the module's docstring)."""
    from texprep.render.camera import Camera
    from texprep.render.env import sky_environment
    from texprep.render.job import load_asset
    from texprep.render.scene import RenderOptions, render

    env = sky_environment()
    band = seam_band(covered)
    result: dict[str, Any] = {m: {"views": {}} for m in MODES}
    with tempfile.TemporaryDirectory(prefix="texprep-measure-") as work:
        old = load_asset(model, Path(work) / "old")
        new = load_asset(out, Path(work) / "new")
        for v in views:
            cam = Camera.view(v)
            seam_px, obj_px = screen_mask(baked.mesh, band, cam, size)
            for mode in MODES:
                o = RenderOptions(mode=mode, size=size, camera=cam)
                a = render(old, env, o, cache_dir=cache_dir).image
                b = render(new, env, o, cache_dir=cache_dir).image
                result[mode]["views"][v] = {"ssim": ssim(a, b), "mean_abs": mean_abs(a, b),
                                            "object_ssim": ssim(a, b, obj_px), "object_mean_abs": mean_abs(a, b, obj_px),
                                            "seam_mean_abs": mean_abs(a, b, seam_px), "seam_pixels": int(seam_px.sum())}
    for mode in MODES:
        per = result[mode]["views"].values()
        result[mode]["ssim_min"] = min(p["ssim"] for p in per)
        result[mode]["ssim_mean"] = float(np.mean([p["ssim"] for p in per]))
        result[mode]["mean_abs"] = float(np.mean([p["mean_abs"] for p in per]))
        result[mode]["seam_mean_abs"] = float(np.mean([p["seam_mean_abs"] for p in per]))
    result["density"] = densities(src, baked)
    result["render_size"] = size
    return result

