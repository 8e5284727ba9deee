"""Time the renderer on llvmpipe: a PBR frame, the environment precompute, a small batch.

usage: python benchmarks/bench_render.py [--size 1024] [--repeat 5] [--env ENV.hdr]

1. A 1024² 4x multisampled PBR frame of a ~100k-triangle model (an icosphere with spherical
   UVs and tangents) after warm-up, against its peer in the same run: a plain 16-point-light
   GGX shader (inline below) drawing the same buffers at the same size (target <= 0.25 s); the
   peer draws every face and shades every fragment; texprep culls the back faces of closed
   meshes and shades deferred, once per pixel after the MSAA resolve (docs/render.md). The
   same frame with a 1024² PBR pack (albedo, normal, ARM maps) is timed too, and one frame's
   passes, each ended by glFinish (clear, G-buffer, resolve, lighting, readback).
2. The IBL precompute of a 1k HDR (target <= 5 s), then the cached load.
3. A batch: 3 models x 3 methods x 2 views, pbr at 512² (target <= 60 s).
Best-of-repeat wall clock; the load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from timing import best_of, data_root

from texprep.geometry.layout import apply_layout
from texprep.geometry.tangents import compute_tangents
from texprep.geometry.unwrap import UnwrapOptions, project
from texprep.render import gl
from texprep.render.camera import Camera
from texprep.render.env import lighting, load_environment, sky_environment
from texprep.render.scene import RenderOptions, prepare, render, vertex_layout, vertex_names
from texprep.samples.models import bust, capsule, torus
from texprep.types import Mesh

PEER_FRAG = """
#version 330
in vec3 v_world; in vec3 v_normal; in vec2 v_uv; in vec4 v_tangent;
uniform vec3 cam_pos; uniform vec3 lights[16];
out vec4 frag;
void main() {
    vec3 n = normalize(v_normal), v = normalize(cam_pos - v_world), c = vec3(0.0);
    float a = 0.25, nv = max(dot(n, v), 1e-4);
    for (int i = 0; i < 16; ++i) {
        vec3 l = normalize(lights[i] - v_world), h = normalize(v + l);
        float nl = max(dot(n, l), 0.0), nh = max(dot(n, h), 0.0);
        float d = a * a / (3.14159 * pow(nh * nh * (a * a - 1.0) + 1.0, 2.0));
        float k = 0.125, g = nv / (nv * (1.0 - k) + k) * nl / (nl * (1.0 - k) + k);
        float f = 0.04 + 0.96 * pow(1.0 - max(dot(v, h), 0.0), 5.0);
        c += (0.8 / 3.14159 + d * g * f / (4.0 * nv * max(nl, 1e-4))) * nl * 0.2;
    }
    frag = vec4(pow(c / (1.0 + c), vec3(1.0 / 2.2)), 1.0);
}
"""


def big_model(subdivisions: int = 6) -> Mesh:
    s = trimesh.creation.icosphere(subdivisions=subdivisions)  # 81920 faces at 6; 7 is 327k
    m = Mesh(np.asarray(s.vertices), np.asarray(s.faces), normals=np.asarray(s.vertex_normals), name="sphere")
    faces = m.n_faces
    if faces < 100_000:  # add a torus to pass 100k triangles
        t = trimesh.creation.torus(1.2, 0.2, major_sections=256, minor_sections=48)
        n = len(m.positions)
        m = Mesh(np.vstack([m.positions, t.vertices]), np.vstack([m.indices, t.faces + n]),
                 normals=np.vstack([m.normals, t.vertex_normals]), name="sphere+torus")
    return compute_tangents(apply_layout(m, project(m, UnwrapOptions("spherical"))))


def peer_frame(mesh: Mesh, size: int) -> callable:
    import moderngl

    ctx = gl.context()
    prog = ctx.program(vertex_shader=gl.shader_source("mesh.vert"), fragment_shader=PEER_FRAG)
    prep = prepare(mesh)
    cam = Camera.view("three-quarter")
    view, proj = cam.matrices()
    prog["mvp"].write((proj @ view).astype(np.float32).T.tobytes())
    prog["cam_pos"].value = tuple(cam.eye())
    rng = np.random.default_rng(0)
    prog["lights"].write((rng.normal(size=(16, 3)) * 3).astype(np.float32).tobytes())
    vbo, ibo = ctx.buffer(prep.vertices.tobytes()), ctx.buffer(prep.indices.tobytes())
    vao = ctx.vertex_array(prog, [(vbo, vertex_layout(prog), *vertex_names(prog))], index_buffer=ibo, index_element_size=4)
    fbo = ctx.framebuffer(ctx.renderbuffer((size, size), 4, samples=4), ctx.depth_renderbuffer((size, size), samples=4))
    out = ctx.framebuffer(ctx.renderbuffer((size, size), 4))

    def frame():
        # the same work as render(): upload the mesh, draw, resolve, read back
        v2, i2 = ctx.buffer(prep.vertices.tobytes()), ctx.buffer(prep.indices.tobytes())
        fbo.use()
        fbo.clear(0, 0, 0, 1, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        vao.render()
        ctx.copy_framebuffer(out, fbo)
        out.read(components=3)
        v2.release()
        i2.release()
    return frame


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=5)
    data = data_root()
    ap.add_argument("--env", default=str(data / "envmaps" / "venice_sunset_1k.hdr"))
    a = ap.parse_args()
    print(f"renderer: {gl.renderer()}; load average before: {os.getloadavg()}")
    env = load_environment(a.env) if Path(a.env).exists() else sky_environment(1024)
    with tempfile.TemporaryDirectory() as cache:
        t0 = time.perf_counter()
        ibl = lighting(env, cache)
        pre = time.perf_counter() - t0
        cached = best_of(lambda: lighting(env, cache), 3)
        print(f"IBL precompute of {env.name} {env.pixels.shape[1]}x{env.pixels.shape[0]}: {pre:.2f} s (target 5 s); "
              f"cached load {cached * 1000:.1f} ms")
        mesh = big_model()
        opts = RenderOptions(size=a.size, camera=Camera.view("three-quarter"), samples=4)
        render(mesh, env, opts, ibl=ibl)  # warm-up: shader compile
        ours = best_of(lambda: render(mesh, env, opts, ibl=ibl), a.repeat)
        from dataclasses import replace

        single = best_of(lambda: render(mesh, env, replace(opts, samples=0), ibl=ibl), a.repeat)
        print(f"  the same frame without MSAA: {single:.3f} s (4x MSAA costs {ours / single:.2f}x on this driver)")
        with tempfile.TemporaryDirectory() as work:
            from texprep.ingest import ingest_pack
            from texprep.samples.packs import write_sample_pack
            from texprep.types import Asset

            raw = write_sample_pack(Path(work) / "raw", normal="dx", size=1024)
            textured = Asset(mesh, ingest_pack(raw, Path(work) / "pack", tile_size_m=0.5))
            render(textured, env, opts, ibl=ibl)  # warm-up: this variant's shader, the map uploads
            maps = best_of(lambda: render(textured, env, opts, ibl=ibl), a.repeat)
        print(f"  the same frame with a 1024² albedo/normal/ARM pack: {maps:.3f} s")
        passes: dict[str, float] = {}
        t0 = time.perf_counter()
        render(mesh, env, opts, ibl=ibl, timings=passes)
        whole = time.perf_counter() - t0
        print("  one frame's passes (each ended by glFinish): " + ", ".join(f"{k} {v * 1000:.1f}" for k, v in passes.items())
              + f", Python around them {(whole - sum(passes.values())) * 1000:.1f} ms")
        peer = peer_frame(mesh, a.size)
        peer()
        theirs = best_of(peer, a.repeat)
        print(f"PBR frame {a.size}² 4xMSAA, {mesh.n_faces} triangles: {ours:.3f} s (with maps {maps:.3f} s); "
              f"plain 16-light GGX peer {theirs:.3f} s; ratio {ours / theirs:.2f} (target 0.25 s)")
        t0 = time.perf_counter()
        n = 0
        for model in (bust(), capsule(), torus()):
            for method in ("spherical", "cylindrical", "box"):
                m = compute_tangents(apply_layout(model, project(model, UnwrapOptions(method))))
                for view in ("three-quarter", "front"):
                    render(m, env, RenderOptions(size=512, camera=Camera.view(view)), ibl=ibl)
                    n += 1
        batch = time.perf_counter() - t0
        print(f"batch of {n} frames (3 models x 3 methods x 2 views, 512², unwrap included): {batch:.1f} s (target 60 s)")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    sys.exit(main())
