"""Deferred pbr: the material into a lean multisampled G-buffer, one resolve, lit once per pixel.

Pass 1 (shaders/gbuffer.frag) draws each primitive with its material into three targets (four
when something emits), all cleared to 0, at the frame's MSAA; the resolve averages the samples,
so an edge pixel holds coverage c and c-weighted sums. Pass 2 (shaders/shade.frag, a full-screen
quad) divides by c, lights, tone-maps and blends over the environment. Targets, textures and
buffers are kept between frames (texprep.render.resources). docs/render.md, "Deferred pbr".
"""

from __future__ import annotations

import numpy as np

from texprep.render.env import Environment, Lighting, env_texture
from texprep.render.scene import (
    RenderOptions,
    bind_lighting,
    bind_surface,
    cull,
    draw_parts,
    emissive_factor,
    map_defines,
    set_uniform,
)
from texprep.types import Asset

# name, components, dtype: 4 + 8 + 4 (+ 4) bytes a sample (the first layout was 26); "srgb" is
# RGBA8 holding sRGB-encoded colour: drawn and resolved with GL_FRAMEBUFFER_SRGB on, so the GPU
# encodes linear writes, averages samples in linear light and decodes on fetch (8 bits without
# dark banding, and the resolve of the old half-float targets)
GBUFFER = (("g_albedo", 4, "srgb"), ("g_normal", 4, "f2"), ("g_material", 4, "f1"), ("g_emissive", 4, "srgb"))
SRGB8_ALPHA8 = 0x8C43
FRAMEBUFFER_SRGB = 0x8DB9


def _target(ctx, size: int, components: int, kind: str, samples: int):
    """A multisampled render target (samples > 0) or a texture the lighting pass reads."""
    if kind == "srgb":  # a (multisample) texture: moderngl's renderbuffer=True drops the sRGB format
        return ctx.texture((size, size), components, samples=samples, internal_format=SRGB8_ALPHA8)
    if samples:
        return ctx.renderbuffer((size, size), components, samples=samples, dtype=kind)
    return ctx.texture((size, size), components, dtype=kind)


class Targets:
    """The G-buffer at ``samples`` (multisampled targets; without MSAA the textures themselves),
    the resolved textures the lighting pass reads, and the RGBA8 output."""

    def __init__(self, ctx, size: int, samples: int, emissive: bool) -> None:
        layout = GBUFFER if emissive else GBUFFER[:3]
        self.flat = [_target(ctx, size, c, t, 0) for _, c, t in layout]
        self.ms = [_target(ctx, size, c, t, samples) for _, c, t in layout] if samples else []
        self.depth = ctx.depth_renderbuffer((size, size), samples=samples)
        self.gbuffer = ctx.framebuffer(color_attachments=self.ms or self.flat, depth_attachment=self.depth)
        self.resolved = ctx.framebuffer(color_attachments=self.flat) if samples else None
        self.out = ctx.framebuffer(color_attachments=[ctx.renderbuffer((size, size), 4)])
        self.names = [n for n, _, _ in layout]
        per_sample = sum(c * (2 if t == "f2" else 1) for _, c, t in layout) + 4  # + depth
        self.nbytes = size * size * (per_sample * max(samples, 1) + per_sample + 4)

    def objects(self) -> list:
        out = [self.gbuffer, self.out, *self.out.color_attachments, self.depth, *self.flat, *self.ms]
        return out + ([self.resolved] if self.resolved is not None else [])


def targets(size: int, samples: int, emissive: bool) -> Targets:
    from texprep.render import gl, resources

    def build():
        t = Targets(gl.context(), size, samples, emissive)
        return t, t.objects(), t.nbytes

    return resources.cached("gbuffer", (resources.PROCESS,), build, size, samples, emissive)


def background_texture(env: Environment):
    """The environment drawn behind the model (no mipmaps: it is looked up at level 0)."""
    from texprep.render import resources

    def build():
        tex = env_texture(env.pixels, mipmaps=False)
        return tex, [tex], env.pixels.size * 4

    return resources.cached("background", (env,), build)


def render_pbr(asset: Asset, env: Environment, options: RenderOptions, light: Lighting, vp: np.ndarray,
               vbo, ibo, timings: dict | None = None, grid: int = 1) -> np.ndarray:
    """The (size, size, 3) uint8 sRGB picture, row 0 at the top; ``timings`` (when given) gets the
    seconds of each pass, each ended by glFinish (the benchmark's profile; slower in all); ``grid``
    K > 1: the frame holds K x K samples a pixel of a supersampled picture (reflections then trace
    the specular lobe with several rays a sample, shade.frag's LOBE)."""
    import time

    import moderngl

    from texprep.render import gl
    from texprep.render.scene import vertex_content

    ctx = gl.context()
    clock = [time.perf_counter()]

    def mark(name: str) -> None:
        if timings is not None:
            ctx.finish()
            clock.append(time.perf_counter())
            timings[name] = timings.get(name, 0.0) + clock[-1] - clock[-2]

    size = options.size
    # the sRGB targets are multisample textures: their own limit counts too (equal on llvmpipe)
    limit = min(ctx.max_samples, int(ctx.info.get("GL_MAX_COLOR_TEXTURE_SAMPLES", ctx.max_samples)))
    samples = min(options.samples, limit) if options.samples > 1 else 0
    parts = draw_parts(asset)
    emits = any(any(emissive_factor(m)) for _, _, m in parts)
    t = targets(size, samples, emits)
    view, proj = options.camera.matrices()
    eye = tuple(float(c) for c in options.camera.eye())
    vaos: dict = {}  # id(program variant) -> its vertex array
    quad = None
    try:
        t.gbuffer.use()
        ctx.enable_direct(FRAMEBUFFER_SRGB)  # the sRGB targets: encode on write, resolve in linear light
        mark("setup")
        t.gbuffer.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        mark("clear")
        ctx.enable(moderngl.DEPTH_TEST)
        cull(ctx, asset.mesh)
        for first, count, material in parts:
            part = asset.replace(material=material)
            gprog = gl.program("mesh.vert", "gbuffer.frag", map_defines(part) + (("EMISSION",) if emits else ()))
            if id(gprog) not in vaos:
                gprog["mvp"].write(vp.T.tobytes())
                vaos[id(gprog)] = ctx.vertex_array(gprog, vertex_content(gprog, vbo, part),
                                               index_buffer=ibo, index_element_size=4)
            set_uniform(gprog, "cam_pos", eye)
            bind_surface(ctx, gprog, part, options, None, [])
            vaos[id(gprog)].render(moderngl.TRIANGLES, vertices=count * 3, first=first * 3)
        mark("gbuffer")
        ctx.disable(moderngl.CULL_FACE)  # the context is shared: the quad below is never culled
        ctx.disable(moderngl.DEPTH_TEST)
        if t.resolved is not None:
            ctx.copy_framebuffer(t.resolved, t.gbuffer)  # the MSAA resolve of every target
        ctx.disable_direct(FRAMEBUFFER_SRGB)
        mark("resolve")
        shade = gl.program("quad.vert", "shade.frag", (("EMISSION",) if emits else ())
                           + (("BACKGROUND",) if options.background else ())
                           + (("REFLECTIONS",) if options.reflections else ())
                           + (("LOBE",) if options.reflections and grid > 1 else ()))
        unit = bind_lighting(shade, options, light, 0)
        for name, tex in zip(t.names, t.flat, strict=True):
            tex.use(unit)
            set_uniform(shade, name, unit)
            unit += 1
        if options.background:
            background_texture(env).use(unit)
            set_uniform(shade, "env_map", unit)
        shade["inv_vp"].write(np.linalg.inv(proj @ view).astype(np.float32).T.tobytes())
        set_uniform(shade, "cam_pos", eye)
        if "vp" in shade:
            shade["vp"].write(vp.astype(np.float32).T.tobytes())
        t.out.use()
        quad = ctx.vertex_array(shade, [(gl.quad(), "2f", "in_pos")])
        quad.render()
        mark("shade")
        raw = t.out.read(components=3)
        mark("readback")
    finally:
        ctx.disable_direct(FRAMEBUFFER_SRGB)
        for vao in vaos.values():
            vao.release()
        if quad is not None:
            quad.release()
    image = np.frombuffer(raw, dtype=np.uint8).reshape(size, size, 3)[::-1].copy()
    mark("flip")
    return image
