"""Rasterise the new mesh in its new UV space on the GL context and read every source map there.

One draw per primitive (its material's maps and factors bound) into four half-float targets at
the atlas size: base colour (linear, alpha), ORM (occlusion, roughness, metalness), the normal
in the new tangent frame (alpha = coverage) and emission. Source images are uploaded in image
row order, so glTF's uv (top-left origin) addresses them directly; base colour and emission as
sRGB textures (filtered in linear light); every map with mipmaps and 16x anisotropy, read by
textureGrad with the uv's derivatives: the new texel's footprint in the old texture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from texprep.transfer.layout import Baked
from texprep.transfer.source import Source

SLOTS = ("base", "mr", "normal", "occlusion", "emissive")
SRGB8_ALPHA8 = 0x8C43
FIELDS = ("base", "orm", "normal", "emissive")


@dataclass(frozen=True, eq=False)
class Maps:
    """The atlas maps as float32 (size, size, 4), row 0 = glTF's v = 0; ``covered`` per texel."""

    base: np.ndarray
    orm: np.ndarray
    normal: np.ndarray
    emissive: np.ndarray
    covered: np.ndarray


def _vertices(baked: Baked) -> np.ndarray:
    m = baked.mesh
    old_t = baked.old_tangents if baked.old_tangents is not None else np.zeros((m.n_vertices, 4))
    return np.hstack([m.uvs, baked.old_uv0, baked.old_uv1, m.normals, old_t, m.tangents]).astype(np.float32)


def _upload(ctx, slot):
    import moderngl

    h, w = slot.pixels.shape[:2]
    data = np.ascontiguousarray(slot.pixels).tobytes()
    if slot.srgb:
        tex = ctx.texture((w, h), 4, data, internal_format=SRGB8_ALPHA8)
    else:
        tex = ctx.texture((w, h), 4, data)
    tex.build_mipmaps()
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    tex.anisotropy = 16.0
    tex.repeat_x, tex.repeat_y = slot.wrap[0] == 1, slot.wrap[1] == 1  # mirrored: folded in the shader
    return tex


def _transform(slot) -> bytes:
    """KHR_texture_transform as a column-major mat3 (read.UvTransform's formula)."""
    t = slot.transform
    c, s = np.cos(t.rotation), np.sin(t.rotation)
    sx, sy = t.scale
    m = np.array([[c * sx, s * sy, t.offset[0]], [-s * sx, c * sy, t.offset[1]], [0, 0, 1]], np.float32)
    return m.T.tobytes()


def rasterise(src: Source, baked: Baked) -> Maps:
    """Every map of every source material, read at the new atlas's texels."""
    import moderngl

    from texprep.render import gl

    ctx = gl.context()
    size = baked.size
    prog = gl.program("transfer.vert", "transfer.frag")
    objects: list = []
    try:
        vbo = ctx.buffer(_vertices(baked).tobytes())
        ibo = ctx.buffer(baked.mesh.indices.astype(np.uint32).tobytes())
        objects += [vbo, ibo]
        names = ["in_new_uv", "in_uv0", "in_uv1", "in_normal", "in_old_tangent", "in_new_tangent"]
        fmts = ["2f", "2f", "2f", "3f", "4f", "4f"]
        layout = " ".join(f if n in prog else f"{f[0]}x4" for n, f in zip(names, fmts, strict=True))
        vao = ctx.vertex_array(prog, [(vbo, layout, *[n for n in names if n in prog])], index_buffer=ibo,
                               index_element_size=4)
        f = baked.mesh.indices
        edges = np.stack([f, f[:, [1, 2, 0]]], axis=2).reshape(-1, 6).astype(np.uint32)  # 3 edges a face, in order
        ebo = ctx.buffer(edges.tobytes())
        lines = ctx.vertex_array(prog, [(vbo, layout, *[n for n in names if n in prog])], index_buffer=ebo,
                                 index_element_size=4)
        objects += [vao, ebo, lines]
        targets = [ctx.texture((size, size), 4, dtype="f2") for _ in FIELDS]
        objects += targets
        fbo = ctx.framebuffer(color_attachments=targets)
        objects.append(fbo)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.disable(moderngl.CULL_FACE | moderngl.DEPTH_TEST | moderngl.BLEND)  # mirrored charts wind the other way
        for first, count, m in src.parts:
            mat = src.materials[m]
            textures = {name: _upload(ctx, slot) for name, slot in mat.slots.items()}
            objects += list(textures.values())
            has, sets, wraps, mats = [0] * 5, [0] * 5, [(1, 1)] * 5, [np.eye(3, dtype=np.float32).tobytes()] * 5
            for i, name in enumerate(SLOTS):
                slot = mat.slots.get(name)
                if slot is None:
                    continue
                textures[name].use(i)
                has[i], sets[i], wraps[i], mats[i] = 1, slot.texcoord, slot.wrap, _transform(slot)
            _set(prog, "maps", tuple(range(5)))
            _set(prog, "has_map", tuple(has))
            _set(prog, "texcoord", tuple(sets))
            _set(prog, "wrap", tuple(wraps))
            if "transform" in prog:
                prog["transform"].write(b"".join(mats))
            _set(prog, "base_color", mat.base_color)
            _set(prog, "metallic_f", mat.metallic)
            _set(prog, "roughness_f", mat.roughness)
            _set(prog, "emissive_f", mat.emissive)
            _set(prog, "normal_scale", mat.slots["normal"].scale if "normal" in mat.slots else 1.0)
            _set(prog, "occlusion_strength", mat.slots["occlusion"].scale if "occlusion" in mat.slots else 1.0)
            # the chart borders first as lines: texels an edge crosses whose centre no triangle
            # covers get the edge's own values (conservative borders), then the faces over them
            lines.render(moderngl.LINES, vertices=count * 6, first=first * 6)
            vao.render(moderngl.TRIANGLES, vertices=count * 3, first=first * 3)
            for t in textures.values():  # one material's maps at a time in memory
                t.release()
                objects.remove(t)
        out = [np.frombuffer(fbo.read(components=4, dtype="f2", attachment=i), np.float16)
               .reshape(size, size, 4)[::-1].astype(np.float32) for i in range(len(FIELDS))]
    finally:
        for o in reversed(objects):
            o.release()
    covered = out[2][..., 3] > 0.5
    return Maps(*out, covered=covered)


def _set(prog, name, value) -> None:
    if name in prog:
        prog[name].value = value
