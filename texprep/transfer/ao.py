"""Geometry ambient occlusion baked into atlas texels, on the GL context: hemisphere depth maps.

For N directions spread evenly over the sphere (a Fibonacci lattice), the mesh is drawn once as
an orthographic depth map seen from that direction; then the atlas is drawn in UV space and every
texel's surface point p (moved off the surface by a few depth-map texels along n) is tested
against the map with hardware PCF. AO(p) = sum over directions d of (n.d)+ V(p, d) / sum (n.d)+:
the cosine-weighted visible fraction of the hemisphere, what an irradiance integral under a
uniform sky would lose (docs/transfer.md, "AO model"). Depth maps rather than ray marching a
depth stack: one raster pass per direction over the whole mesh is what llvmpipe does fastest,
and the cost is independent of the atlas size (the second pass is a cheap texel loop).
"""

from __future__ import annotations

import math

import numpy as np

from texprep.types import Mesh

DEPTH_SIZE = 1024  # texels across each depth map (the mesh's bounding sphere)
AO_ROLE = "geometry_ao"  # MaterialPack role of a baked AO map on UV set 1 (stage bake.ao; glTF texCoord 1)


def directions(n: int) -> np.ndarray:
    """``n`` unit vectors spread evenly over the sphere (Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    phi = math.pi * (3 - math.sqrt(5)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _ortho(d: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """World -> clip of an orthographic camera looking along -d at the bounding sphere."""
    fwd = -d
    up = np.array([0.0, 1.0, 0.0]) if abs(fwd[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    eye = centre + d * 2 * radius
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -fwd
    view[:3, 3] = -view[:3, :3] @ eye
    near, far = radius, 3 * radius
    proj = np.diag([1 / radius, 1 / radius, -2 / (far - near), 1.0])
    proj[2, 3] = -(far + near) / (far - near)
    return proj @ view


def bake(mesh: Mesh, uvs: np.ndarray, size: int, rays: int = 64, distance: float | None = None,
         covered: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """(AO per texel (size, size) float32 in [0, 1], row 0 = v = 1; figures). ``rays``: directions
    per hemisphere (2 x rays over the sphere); ``distance``: occluders farther than this (model
    units, measured to the first surface seen from outside along the direction) are ignored."""
    ao, hit, stats = bake_texels(mesh, uvs, size, rays, distance, covered)
    return ao, stats


def filled(ao: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """``ao`` with every texel outside the charts given its nearest chart texel's value (gutters)."""
    from texprep.transfer.gutter import fill, nearest_covered

    return fill(ao[..., None], covered, nearest_covered(covered))[..., 0]


def bake_texels(mesh: Mesh, uvs: np.ndarray, size: int, rays: int = 64, distance: float | None = None,
                covered: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """``bake`` plus the texels the charts cover (those some direction's cosine reached)."""
    import moderngl

    from texprep.render import gl

    ctx = gl.context()
    pos = mesh.positions
    centre = 0.5 * (pos.min(0) + pos.max(0))
    radius = float(np.linalg.norm(pos - centre, axis=1).max()) or 1.0
    dirs = directions(2 * rays)
    texel = 2 * radius / DEPTH_SIZE
    objs: list = []
    try:
        vbo = ctx.buffer(np.hstack([uvs, pos, mesh.normals]).astype(np.float32).tobytes())
        ibo = ctx.buffer(mesh.indices.astype(np.uint32).tobytes())
        objs += [vbo, ibo]
        dprog = gl.program("ao_depth.vert", "ao_depth.frag")
        aprog = gl.program("ao_accum.vert", "ao_accum.frag")
        dvao = ctx.vertex_array(dprog, [(vbo, "2x4 3f 3x4", "in_pos")], index_buffer=ibo, index_element_size=4)
        avao = ctx.vertex_array(aprog, [(vbo, "2f 3f 3f", "in_uv", "in_pos", "in_normal")], index_buffer=ibo,
                                index_element_size=4)
        depth = ctx.depth_texture((DEPTH_SIZE, DEPTH_SIZE))
        depth.compare_func = "<="
        depth.filter = (moderngl.LINEAR, moderngl.LINEAR)
        depth.repeat_x = depth.repeat_y = False
        dcolor = ctx.renderbuffer((DEPTH_SIZE, DEPTH_SIZE), 1)
        dfbo = ctx.framebuffer([dcolor], depth)
        acc = ctx.texture((size, size), 4, dtype="f4")
        afbo = ctx.framebuffer([acc])
        objs += [dvao, avao, depth, dcolor, dfbo, acc, afbo]
        raw = None
        if distance is not None:  # the same depths read as numbers: a second, plain copy per direction
            raw = ctx.texture((DEPTH_SIZE, DEPTH_SIZE), 1, dtype="f4")
            raw.filter = (moderngl.NEAREST, moderngl.NEAREST)
            objs.append(raw)
        afbo.use()
        afbo.clear(0, 0, 0, 0)
        ctx.disable(moderngl.CULL_FACE)
        for d in dirs:
            m = _ortho(d, centre, radius).astype(np.float32)
            dfbo.use()
            dfbo.clear(depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.BLEND)
            dprog["mvp"].write(m.T.tobytes())
            dvao.render(moderngl.TRIANGLES)
            if raw is not None:
                raw.write(depth.read())
            afbo.use()
            ctx.disable(moderngl.DEPTH_TEST)
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.ONE, moderngl.ONE
            depth.use(0)
            aprog["depth_map"].value = 0
            if raw is not None:
                raw.use(1)
                aprog["front_depth"].value = 1
            aprog["light_mvp"].write(m.T.tobytes())
            aprog["dir"].value = tuple(float(c) for c in d)
            aprog["offset"].value = 2.0 * texel
            aprog["bias"].value = 1.5 * texel / (2 * radius)  # depth spans 2 radii over [0, 1]
            if "max_depth" in aprog:
                aprog["max_depth"].value = float(distance / (2 * radius)) if distance is not None else 0.0
            avao.render(moderngl.TRIANGLES)
        data = np.frombuffer(afbo.read(components=4, dtype="f4"), np.float32).reshape(size, size, 4)[::-1]
    finally:
        ctx.disable(moderngl.BLEND)
        ctx.disable(moderngl.DEPTH_TEST)
        for o in reversed(objs):
            o.release()
    weight = data[..., 1]
    ao = np.where(weight > 0, data[..., 0] / np.maximum(weight, 1e-12), 1.0).astype(np.float32)
    inside = covered if covered is not None else weight > 0
    stats = {"model": "hemisphere depth maps", "directions": int(len(dirs)), "depth_map": DEPTH_SIZE,
             "distance": distance, "mean": float(ao[inside].mean()) if inside.any() else 1.0,
             "p5": float(np.percentile(ao[inside], 5)) if inside.any() else 1.0}
    return ao, inside, stats
