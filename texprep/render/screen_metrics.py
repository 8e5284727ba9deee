"""Distortion as a camera sees it: per-pixel surface -> texture maps from screen derivatives.

shaders/measure.frag writes, per pixel, J_uv = [d(uv)/dx d(uv)/dy] (2x2) and J_p = [dP/dx dP/dy]
(3x2). With the Gram matrix G = J_pᵀ J_p, the surface -> texture map T = J_uv J_p⁺ has
T Tᵀ = J_uv G⁻¹ J_uvᵀ, whose eigenvalues are σ1², σ2²; σ1 σ2 = |det J_uv| / √det G. Then, as
docs/metrics.md but with pixel weights w = 1 / N: k = √(Σ|det J_uv| / Σ√det G), σ̂ = σ / k,
L2 = √(Σ w (σ̂1⁻² + σ̂2⁻²) / 2), K = σ1 / σ2, and texels per pixel = √|det J_uv| × resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from texprep.errors import InputError
from texprep.render.camera import Camera
from texprep.render.scene import mesh_buffers, vertex_layout, vertex_names
from texprep.types import Mesh


@dataclass(frozen=True, eq=False)
class ScreenSample:
    """Per covered pixel: σ1, σ2 (surface -> UV), surface area and UV area per pixel, face index."""

    sigma1: np.ndarray
    sigma2: np.ndarray
    area3d: np.ndarray
    area_uv: np.ndarray
    face: np.ndarray
    size: int


def sample(mesh: Mesh, camera: Camera, size: int = 512) -> ScreenSample:
    """Draw ``mesh``'s derivatives from ``camera`` (no multisampling: one sample per pixel)."""
    import moderngl

    from texprep.render import gl

    if mesh.uvs is None:
        raise InputError("the model has no UVs to measure", mesh.name)
    ctx = gl.context()
    prep, vbo, ibo = mesh_buffers(mesh)  # shared with the frames of the same mesh
    view, proj = camera.matrices()
    prog = gl.program("mesh.vert", "measure.frag")
    prog["mvp"].write((proj @ view).astype(np.float32).T.tobytes())
    targets = [ctx.texture((size, size), 4, dtype="f4") for _ in range(3)]
    depth = ctx.depth_renderbuffer((size, size))
    fbo = ctx.framebuffer(color_attachments=targets, depth_attachment=depth)
    vao = ctx.vertex_array(prog, [(vbo, vertex_layout(prog), *vertex_names(prog))], index_buffer=ibo, index_element_size=4)
    try:
        fbo.use()
        fbo.clear(0, 0, 0, 0, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        vao.render(moderngl.TRIANGLES)
        uv, dx, dy = (np.frombuffer(fbo.read(components=4, dtype="f4", attachment=i), np.float32).reshape(-1, 4)
                      for i in range(3))
    finally:
        for o in (vao, fbo, depth, *targets):
            o.release()
    covered = dx[:, 3] > 0.5
    ju = uv[covered].astype(np.float64).reshape(-1, 2, 2)  # [dudx dvdx dudy dvdy]
    jx = np.stack([ju[:, 0, :], ju[:, 1, :]], axis=-1)  # columns = d/dx, d/dy of (u, v)
    a, b = dx[covered, :3].astype(np.float64), dy[covered, :3].astype(np.float64)
    g11, g12, g22 = (a * a).sum(1), (a * b).sum(1), (b * b).sum(1)
    det_g = g11 * g22 - g12 * g12
    ok = det_g > 0
    inv = np.stack([np.stack([g22, -g12], -1), np.stack([-g12, g11], -1)], -2) / np.where(ok, det_g, 1)[:, None, None]
    m = jx @ inv @ np.swapaxes(jx, 1, 2)
    tr, det = m[:, 0, 0] + m[:, 1, 1], m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
    disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0))
    s1 = np.sqrt(np.maximum(tr / 2 + disc, 0))
    area_uv = np.abs(jx[:, 0, 0] * jx[:, 1, 1] - jx[:, 0, 1] * jx[:, 1, 0])
    area3d = np.sqrt(np.maximum(det_g, 0)) / prep.scale ** 2  # back in the asset's units
    s1 = s1 * prep.scale
    s2 = np.where(s1 > 0, area_uv / np.maximum(area3d, 1e-300) / np.maximum(s1, 1e-300), 0)
    keep = ok & (area_uv > 0) & (s2 > 0)
    face = dy[covered, 3].astype(np.int64)
    return ScreenSample(s1[keep], s2[keep], area3d[keep], area_uv[keep], face[keep], size)


def summarize(s: ScreenSample, resolution: int | None = None) -> dict:
    """Pixel-weighted L2, K and area figures of one view (docs/render.md)."""
    n = len(s.sigma1)
    if n == 0:
        return {"pixels": 0}
    k = np.sqrt(s.area_uv.sum() / s.area3d.sum())
    h1, h2 = s.sigma1 / k, s.sigma2 / k
    K = s.sigma1 / s.sigma2
    log_area = np.log(h1 * h2)
    out = {
        "pixels": int(n),
        "faces_seen": int(len(np.unique(s.face))),
        "l2_stretch": float(np.sqrt(np.mean((h1 ** -2 + h2 ** -2) / 2))),
        "linf_stretch": float(np.max(1 / h2)),
        "angle": {"mean": float(K.mean()), "p95": float(np.percentile(K, 95)), "max": float(K.max())},
        "area": {"mean_abs_log": float(np.abs(log_area).mean())},
        "scale_k": float(k),
    }
    if resolution:
        tpp = np.sqrt(s.area_uv) * resolution
        out["texels_per_pixel"] = {"mean": float(tpp.mean()), "p5": float(np.percentile(tpp, 5)),
                                   "p95": float(np.percentile(tpp, 95))}
    return out


def per_face(s: ScreenSample, n_faces: int) -> dict[str, np.ndarray]:
    """Pixel-weighted per-face means of σ1, σ2 and K, and each face's pixel count."""
    count = np.bincount(s.face, minlength=n_faces).astype(np.float64)
    safe = np.maximum(count, 1)
    return {"pixels": count, "sigma1": np.bincount(s.face, s.sigma1, n_faces) / safe,
            "sigma2": np.bincount(s.face, s.sigma2, n_faces) / safe,
            "K": np.bincount(s.face, s.sigma1 / s.sigma2, n_faces) / safe}
