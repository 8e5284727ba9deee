"""Draw one frame of an asset: PBR under an environment, or a checker / normals / tangents /
per-face colour view, multisampled, tone mapped (ACES) and sRGB encoded (docs/render.md)."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field, replace

import numpy as np

from texprep.errors import InputError
from texprep.render.camera import Camera, fit_unit_sphere
from texprep.render.env import Environment, Lighting, lighting
from texprep.types import Asset, MaterialPack, Mesh

# user modes -> shader mode; stretch / angle / area are per-face heat maps (shader mode 4),
# seams a checker with the seam edges drawn over it
MODES = {"pbr": 0, "checker": 1, "stretch": 4, "angle": 4, "area": 4, "density": 5, "seams": 1,
         "normals": 2, "tangents": 3, "faces": 4}
NEEDS_UV = ("checker", "stretch", "angle", "area", "density", "seams")
MAX_SIZE = 8192
SUPERSAMPLE = (1, 2, 3, 4)


@dataclass(frozen=True)
class Light:
    """One directional light: the direction it travels, its linear colour and intensity."""

    direction: tuple[float, float, float] = (-0.5, -1.0, -0.4)
    color: tuple[float, float, float] = (1.0, 0.97, 0.92)
    intensity: float = 2.0

    def __post_init__(self) -> None:
        d, c = np.asarray(self.direction, float), np.asarray(self.color, float)
        if d.shape != (3,) or not np.isfinite(d).all() or not np.linalg.norm(d) > 0:
            raise InputError(f"light_dir must be three numbers, not all 0, got {self.direction}")
        if c.shape != (3,) or not np.isfinite(c).all() or (c < 0).any():
            raise InputError(f"light_color must be three numbers >= 0, got {self.color}")
        if not (np.isfinite(self.intensity) and self.intensity >= 0):
            raise InputError(f"light_intensity must be a number >= 0, got {self.intensity}")


@dataclass(frozen=True)
class RenderOptions:
    """What to draw; ``specular`` 0 makes a pure Lambertian (the furnace test)."""

    mode: str = "pbr"
    size: int = 1024
    camera: Camera = field(default_factory=Camera)
    light: Light = field(default_factory=Light)
    exposure: float = 1.0
    tonemap: bool = True
    samples: int = 4
    background: bool = True
    checker_cells: float = 4.0  # checker squares per texture tile (one tile = one texture repeat)
    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    metallic: float = 1.0  # factors on the ARM map (1 = the map; no map = the factor alone)
    roughness: float = 1.0
    specular: float = 1.0
    occlusion: float = 1.0
    reflections: bool = False  # pbr: surfaces reflect the model itself (screen-space rays)
    supersample: int = 1  # k: drawn at k x size, every pixel the linear-light mean of k x k

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"unknown mode {self.mode!r}; choose from {', '.join(MODES)}")
        if isinstance(self.size, bool) or not isinstance(self.size, int) or not 1 <= self.size <= MAX_SIZE:
            raise InputError(f"size must be a whole number of pixels in [1, {MAX_SIZE}], got {self.size}")
        if self.samples not in (0, 1, 2, 4, 8, 16):
            raise InputError(f"samples must be 0, 1, 2, 4, 8 or 16, got {self.samples}")
        if not self.exposure > 0:
            raise InputError(f"exposure must be positive, got {self.exposure}")
        if type(self.supersample) is not int or self.supersample not in SUPERSAMPLE:  # not True, not 2.0
            raise InputError(f"supersample must be 1, 2, 3 or 4, got {self.supersample!r}")
        if self.size * self.supersample > MAX_SIZE:
            raise InputError(f"size x supersample must be at most {MAX_SIZE} pixels, got {self.size} x {self.supersample}")
        if not isinstance(self.reflections, bool):
            raise InputError(f"reflections must be true or false, got {self.reflections!r}")


@dataclass(frozen=True)
class Prepared:
    """A mesh in the renderer's unit sphere, flattened for the GPU."""

    vertices: np.ndarray  # (N, 12) float32: position, normal, uv, tangent
    indices: np.ndarray  # (F * 3,) uint32
    has_uv: bool
    has_tangent: bool
    scale: float  # world units of the asset -> unit-sphere units


def prepare(mesh: Mesh) -> Prepared:
    """Centre and scale ``mesh`` into the unit sphere; fill missing normals (smooth)."""
    from texprep.geometry.normals import smooth_normals

    if mesh.n_faces == 0:
        raise InputError("the model has no triangles to draw", mesh.name)
    centre, scale = fit_unit_sphere(mesh.positions)
    pos = (mesh.positions - centre) * scale
    normals = mesh.normals if mesh.normals is not None else smooth_normals(mesh.positions, mesh.indices)
    uv = mesh.uvs if mesh.uvs is not None else np.zeros((mesh.n_vertices, 2))
    tan = mesh.tangents if mesh.tangents is not None else np.zeros((mesh.n_vertices, 4))
    verts = np.hstack([pos, normals, uv, tan]).astype(np.float32)
    return Prepared(verts, mesh.indices.astype(np.uint32).ravel(), mesh.uvs is not None, mesh.tangents is not None, scale)


_CLOSED: dict[int, tuple[object, bool]] = {}  # id(indices) -> (weakref to them, answer)


def closed_outward(mesh: Mesh) -> bool:
    """Is ``mesh`` closed (every edge, welded by position, has two faces in opposite
    directions) with its faces wound outward (positive volume)? Then back faces are never
    seen and can be culled: half the fragments shaded (docs/render.md). Cached per mesh."""
    import weakref

    key = id(mesh.indices)
    hit = _CLOSED.get(key)
    if hit is not None and hit[0]() is mesh.indices:
        return hit[1]
    from texprep.metrics.charts import weld_positions

    ids = weld_positions(mesh.positions)[mesh.indices]
    a, b = ids.ravel(), ids[:, [1, 2, 0]].ravel()  # directed edges a -> b
    n = int(ids.max()) + 1 if ids.size else 1
    fwd = np.sort(a * n + b)
    ok = bool(len(fwd)) and bool(np.all(fwd[1:] != fwd[:-1]))  # no directed edge twice
    if ok:
        rev = np.sort(b * n + a)
        ok = bool(np.array_equal(fwd, rev))  # each edge's twin runs the other way
    if ok:
        p = mesh.positions[mesh.indices]
        ok = float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()) > 0
    if len(_CLOSED) > 64:
        _CLOSED.clear()
    _CLOSED[key] = (weakref.ref(mesh.indices), ok)
    return ok


@functools.lru_cache(maxsize=16)
def _read_map(path: str, mtime_ns: int, size: int) -> np.ndarray:
    """A map file decoded once per (path, mtime, size): turntables and sheets reuse it."""
    from texprep.ingest import imageio

    px = imageio.read(path)[0]
    px.setflags(write=False)
    return px


def _map_pixels(tm) -> np.ndarray:
    if tm.pixels is not None:
        px = tm.pixels
    else:
        st = os.stat(tm.path)
        px = _read_map(str(tm.path), st.st_mtime_ns, st.st_size)
    px = np.asarray(px)
    if px.ndim == 2:
        px = px[..., None]
    if px.dtype == np.uint16:
        px = (px >> 8).astype(np.uint8)
    elif px.dtype != np.uint8:
        px = (np.clip(px, 0, 1) * 255 + 0.5).astype(np.uint8)
    if px.shape[2] == 1:
        px = np.repeat(px, 3, axis=2)
    if px.shape[2] == 2:
        px = np.concatenate([px, np.zeros_like(px[..., :1])], axis=2)
    return px[..., :4]


def _texture(ctx, px: np.ndarray, srgb: bool):
    import moderngl

    h, w, c = px.shape
    # image row 0 is the top; Mesh.uvs have v up (OpenGL): upload bottom row first
    data = np.ascontiguousarray(px[::-1])
    if srgb:  # decode to linear on the GPU: an sRGB internal format
        internal = 0x8C43 if c == 4 else 0x8C41  # GL_SRGB8_ALPHA8 / GL_SRGB8
        tex = ctx.texture((w, h), c, data.tobytes(), internal_format=internal)
    else:
        tex = ctx.texture((w, h), c, data.tobytes())
    tex.build_mipmaps()
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    tex.anisotropy = 8.0
    return tex


def _material_maps(pack: MaterialPack | None) -> dict[str, tuple[np.ndarray, bool]]:
    """uniform -> (pixels, sRGB?) for albedo, normal, ARM and emissive.

    A texprep pack has an ``arm`` map; a glTF material has ``metallic_roughness`` (G = roughness,
    B = metalness) and maybe ``occlusion`` (R), which are packed into one ARM here.
    """
    out: dict[str, tuple[np.ndarray, bool]] = {}
    if pack is None:
        return out
    for role, uniform, srgb in (("albedo", "albedo_map", True), ("normal", "normal_map", False),
                                ("arm", "arm_map", False), ("emissive", "emissive_map", True)):
        tm = pack.get(role)
        if tm is not None:
            out[uniform] = (_map_pixels(tm), srgb)
    mr, occ = pack.get("metallic_roughness"), pack.get("occlusion")
    if "arm_map" not in out and (mr is not None or occ is not None):
        mr_px = _map_pixels(mr)[..., :3] if mr is not None else None
        occ_px = _map_pixels(occ)[..., :3] if occ is not None else None
        if mr_px is not None and occ_px is not None and mr_px.shape != occ_px.shape:
            from PIL import Image

            occ_px = np.asarray(Image.fromarray(occ_px).resize(mr_px.shape[1::-1]))
        arm = (mr_px if mr_px is not None else np.full_like(occ_px, 255)).copy()
        arm[..., 0] = occ_px[..., 0] if occ_px is not None else 255
        if mr_px is None:
            arm[..., 1:] = 255
        out["arm_map"] = (arm, False)
    return out


def _fbo(ctx, size: int, samples: int):
    if samples > 1:
        samples = min(samples, ctx.max_samples)
        color = ctx.renderbuffer((size, size), 4, samples=samples)
        depth = ctx.depth_renderbuffer((size, size), samples=samples)
    else:
        color = ctx.renderbuffer((size, size), 4)
        depth = ctx.depth_renderbuffer((size, size))
    return ctx.framebuffer(color_attachments=[color], depth_attachment=depth), [color, depth]


@dataclass(frozen=True, eq=False)
class Frame:
    """One rendered picture: (size, size, 3) uint8 sRGB, row 0 at the top."""

    image: np.ndarray
    mode: str
    camera: Camera


def render(target: Asset | Mesh, env: Environment | None, options: RenderOptions = RenderOptions(), *,
           ibl: Lighting | None = None, cache_dir=None, face_colors: np.ndarray | None = None,
           timings: dict | None = None) -> Frame:
    """Draw ``target`` as ``options`` say; ``face_colors`` (F, 3) in [0, 1] for mode "faces";
    ``timings`` receives the seconds of each pbr pass (texprep.render.deferred.render_pbr)."""
    from texprep.render import resources

    asset = target if isinstance(target, Asset) else Asset(target)
    mesh = asset.mesh
    if options.mode in NEEDS_UV and mesh.uvs is None:
        raise InputError(f"the model has no UVs: a {options.mode} view needs them", asset.source.model or mesh.name)
    if options.mode in ("stretch", "angle", "area") and face_colors is None:
        from texprep.render.heatmap import face_colors as heat

        face_colors = heat(mesh, options.mode, asset.texel_aspect)
    if MODES[options.mode] == 4 and (face_colors is None or len(face_colors) != mesh.n_faces):
        raise InputError("mode faces needs one colour per face", mesh.name)
    if options.mode == "pbr" and env is None:
        raise InputError("a pbr render needs an environment")
    k = options.supersample
    drawn = replace(options, size=options.size * k, supersample=1) if k > 1 else options
    with resources.frame():  # nothing this frame holds is released before it is drawn
        data = _draw(asset, env, drawn, ibl, cache_dir, face_colors, timings, k)
    return _finish(downsample(data, k) if k > 1 else data, options)


def downsample(image: np.ndarray, k: int) -> np.ndarray:
    """(k H, k W, 3) uint8 sRGB -> (H, W, 3): each pixel the mean of its k x k block in linear
    light (a box filter: what an MSAA resolve does, over every shaded sample)."""
    from texprep.color import srgb_decode_u8, srgb_encode

    h, w = image.shape[0] // k, image.shape[1] // k
    out = np.empty((h, w, 3), np.uint8)
    band = max(1, (1 << 20) // max(w, 1))  # output rows a step: float copies of ~k² MB, not of the frame
    for r in range(0, h, band):
        rows = image[r * k:(r + band) * k]
        lin = srgb_decode_u8(rows).reshape(-1, k, w, k, 3).mean(axis=(1, 3), dtype=np.float32)
        out[r:r + band] = np.clip(np.rint(srgb_encode(lin) * 255.0), 0, 255)
    return out


def _draw(asset: Asset, env, options: RenderOptions, ibl, cache_dir, face_colors, timings, grid: int = 1) -> np.ndarray:
    import moderngl

    from texprep.render import gl

    mesh = asset.mesh
    ctx = gl.context()
    light = (ibl or _lighting(env, cache_dir)) if options.mode == "pbr" else None  # its own passes first
    if options.mode in ("pbr", "normals"):
        asset = with_tangents(asset)
        mesh = asset.mesh
    prep, vbo, ibo = mesh_buffers(mesh)
    size = options.size
    view, proj = options.camera.matrices()
    vp = (proj @ view).astype(np.float32)
    frame_objects: list = []  # made for this frame only (the per-face colours, the vertex array)
    try:
        if options.mode == "pbr":  # deferred: lit once per pixel after the MSAA resolve
            from texprep.render.deferred import render_pbr

            return render_pbr(asset, env, options, light, vp, vbo, ibo, timings, grid)
        fbo, resolved = _targets(size, options.samples)
        fbo.use()
        # no background: black; the views sit on grey (pbr draws the environment in shade.frag)
        bg = (0.5, 0.5, 0.5) if options.background else (0, 0, 0)
        fbo.clear(*bg, 1.0, depth=1.0)
        prog = gl.program("mesh.vert", "surface.frag")
        ctx.enable(moderngl.DEPTH_TEST)
        cull(ctx, mesh)
        bind_surface(ctx, prog, asset, options, face_colors, frame_objects)
        prog["mvp"].write(vp.T.tobytes())
        prog["cam_pos"].value = tuple(float(c) for c in options.camera.eye())
        prog["mode"].value = MODES[options.mode]
        vao = ctx.vertex_array(prog, [(vbo, vertex_layout(prog), *vertex_names(prog))], index_buffer=ibo, index_element_size=4)
        frame_objects.append(vao)
        vao.render(moderngl.TRIANGLES)
        if options.mode == "seams":
            _draw_seams(ctx, prog, mesh, prep, vbo)
        if resolved is not fbo:
            ctx.copy_framebuffer(resolved, fbo)
        data = np.frombuffer(resolved.read(components=3), dtype=np.uint8).reshape(size, size, 3)[::-1].copy()
    finally:
        ctx.disable(moderngl.CULL_FACE)
        for o in frame_objects:
            o.release()
    return data


def with_tangents(asset: Asset) -> Asset:
    """``asset`` with MikkTSpace tangents when a normal map comes without them (glTF: clients
    SHOULD compute them; the Poly Haven models ship none), kept while the mesh lives."""
    from texprep.render import resources

    mesh = asset.mesh
    if mesh.tangents is not None or mesh.uvs is None:
        return asset
    if not any(m is not None and m.get("normal") is not None for _, _, m in draw_parts(asset)):
        return asset

    def build():
        from texprep.geometry.normals import smooth_normals
        from texprep.geometry.tangents import compute_tangents

        normals = mesh.normals if mesh.normals is not None else smooth_normals(mesh.positions, mesh.indices)
        return compute_tangents(mesh.replace(normals=normals)), [], 0

    return asset.replace(mesh=resources.cached("tangents", (mesh,), build))


def cull(ctx, mesh: Mesh) -> None:
    """Cull back faces of a closed, outward mesh (they are hidden anyway: do not shade them)."""
    import moderngl

    if closed_outward(mesh):
        ctx.enable(moderngl.CULL_FACE)
        ctx.cull_face = "back"
    else:
        ctx.disable(moderngl.CULL_FACE)


def mesh_buffers(mesh: Mesh) -> tuple[Prepared, object, object]:
    """``prepare(mesh)`` and its vertex and index buffers, kept while the mesh lives."""
    from texprep.render import gl, resources

    def build():
        prep = prepare(mesh)
        ctx = gl.context()
        vbo, ibo = ctx.buffer(prep.vertices.tobytes()), ctx.buffer(prep.indices.tobytes())
        return (prep, vbo, ibo), [vbo, ibo], prep.vertices.nbytes + prep.indices.nbytes

    return resources.cached("mesh", (mesh,), build)


def _targets(size: int, samples: int):
    """The colour + depth framebuffer of the surface views and its resolved copy (kept between frames)."""
    from texprep.render import gl, resources

    ctx = gl.context()
    samples = min(samples, ctx.max_samples) if samples > 1 else 0

    def build():
        fbo, att = _fbo(ctx, size, samples)
        if not samples:
            return (fbo, fbo), [fbo, *att], size * size * 8
        res, res_att = _fbo(ctx, size, 0)
        return (fbo, res), [fbo, res, *att, *res_att], size * size * 8 * (samples + 1)

    return resources.cached("targets", (resources.PROCESS,), build, size, samples)


def _finish(data: np.ndarray, options: RenderOptions) -> Frame:
    if options.mode in ("stretch", "angle", "area"):
        from texprep.render.heatmap import with_colorbar

        data = np.array(with_colorbar(data, options.mode))
    data.setflags(write=False)
    return Frame(data, options.mode, options.camera)


def draw_parts(asset: Asset) -> list[tuple[int, int, MaterialPack | None]]:
    """(first face, faces, material) draws: a glTF's primitives each with its own, else one."""
    parts = asset.parts
    if parts and sum(p.n_faces for p in parts) == asset.mesh.n_faces:  # still the loaded mesh
        return [(p.first_face, p.n_faces, p.material) for p in parts]
    return [(0, asset.mesh.n_faces, asset.material)]


_ATTRS = (("in_pos", "3f"), ("in_normal", "3f"), ("in_uv", "2f"), ("in_tangent", "4f"))


def vertex_names(prog) -> list[str]:
    return [n for n, _ in _ATTRS if n in prog]


def vertex_layout(prog) -> str:
    # attributes the compiler dropped are skipped as padding ("3x4" = 3 floats not read)
    return " ".join(fmt if n in prog else f"{fmt[0]}x4" for n, fmt in _ATTRS)


def set_uniform(prog, name, value) -> None:
    if name in prog:
        prog[name].value = value


def material_textures(pack: MaterialPack | None) -> dict:
    """uniform -> GL texture of ``pack``'s maps, uploaded (with mipmaps) once while the pack lives."""
    from texprep.render import gl, resources

    if pack is None:
        return {}

    def build():
        ctx = gl.context()
        tex = {name: _texture(ctx, px, srgb) for name, (px, srgb) in _material_maps(pack).items()}
        nbytes = sum(t.width * t.height * t.components * 4 // 3 for t in tex.values())
        return tex, list(tex.values()), nbytes

    return resources.cached("material", (pack,), build)


def gltf_fields(material: MaterialPack | None) -> dict:
    """The glTF material fields a source material keeps (factors), {} for a texprep pack."""
    from texprep.gltf.source_material import MANIFEST_KEY

    fields = (material.manifest.get(MANIFEST_KEY, {}) if material is not None else {}) or {}
    return fields if isinstance(fields, dict) else {}


def emissive_factor(material: MaterialPack | None) -> tuple[float, float, float]:
    """glTF's emissiveFactor (default 0: a map without a factor is not drawn, as in glTF)."""
    return tuple(float(c) for c in gltf_fields(material).get("emissiveFactor", (0.0, 0.0, 0.0)))


def occlusion1_texture(asset: Asset):
    """(GL texture of the baked AO on UV set 1, vertex buffer of ``uvs1``) of ``asset``, or None.

    Kept apart from ``material_textures``: only gbuffer.frag's OCCLUSION1_MAP variant reads them
    (glTF ``occlusionTexture.texCoord = 1``; stage bake.ao)."""
    from texprep.render import gl, resources
    from texprep.transfer.ao import AO_ROLE

    pack, mesh = asset.material, asset.mesh
    tm = pack.get(AO_ROLE) if pack is not None else None
    if tm is None or mesh.uvs1 is None:
        return None

    def build():
        ctx = gl.context()
        tex, vbo = _texture(ctx, _map_pixels(tm), False), ctx.buffer(mesh.uvs1.astype(np.float32).tobytes())
        return (tex, vbo), [tex, vbo], tex.width * tex.height * 4 + vbo.size

    return resources.cached("occlusion1", (pack, mesh), build)


def vertex_content(prog, vbo, asset: Asset) -> list:
    """The vertex array content of ``prog``: the mesh buffer, and ``uvs1`` where it reads them."""
    content = [(vbo, vertex_layout(prog), *vertex_names(prog))]
    occ1 = occlusion1_texture(asset) if "in_uv1" in prog else None
    if occ1 is not None:
        content.append((occ1[1], "2f", "in_uv1"))
    return content


def map_defines(asset: Asset) -> tuple[str, ...]:
    """The gbuffer.frag variant of ``asset``'s material: which maps it reads."""
    maps = material_textures(asset.material)
    out = [d for d, name in (("ALBEDO_MAP", "albedo_map"), ("ARM_MAP", "arm_map")) if name in maps]
    if occlusion1_texture(asset) is not None:
        out.append("OCCLUSION1_MAP")
    if "normal_map" in maps and asset.mesh.tangents is not None:
        out.append("NORMAL_MAP")
    if "emissive_map" in maps and any(emissive_factor(asset.material)):
        out.append("EMISSIVE_MAP")
    return tuple(out)


def bind_surface(ctx, prog, asset: Asset, o: RenderOptions, face_colors, textures) -> int:
    import moderngl

    unit = 0
    maps = material_textures(asset.material) if o.mode in ("pbr", "normals") else {}
    for name in ("albedo_map", "normal_map", "arm_map", "emissive_map"):
        have = name in maps
        set_uniform(prog, "has_" + name[:-4], have)
        if have:
            maps[name].use(unit)
            set_uniform(prog, name, unit)
            unit += 1
    if "occlusion1_map" in prog and (occ1 := occlusion1_texture(asset)) is not None:
        occ1[0].use(unit)
        set_uniform(prog, "occlusion1_map", unit)
        unit += 1
    if asset.mesh.tangents is None:
        set_uniform(prog, "has_normal", False)
    fields = gltf_fields(asset.material)
    pbr = fields.get("pbr", {})
    emissive = emissive_factor(asset.material)
    set_uniform(prog, "emissive_f", emissive)
    set_uniform(prog, "has_emissive", "emissive_map" in maps and any(emissive))
    base = tuple(np.multiply(o.base_color, pbr.get("baseColorFactor", (1, 1, 1, 1))))
    set_uniform(prog, "base_color", tuple(float(c) for c in base))
    set_uniform(prog, "metallic_f", float(o.metallic * pbr.get("metallicFactor", 1.0)))
    set_uniform(prog, "roughness_f", float(o.roughness * pbr.get("roughnessFactor", 1.0)))
    set_uniform(prog, "occlusion_f", float(o.occlusion))
    set_uniform(prog, "normal_scale", 1.0)
    set_uniform(prog, "checker_cells", float(o.checker_cells))
    res = asset.material.resolution[1] if asset.material is not None and asset.material.resolution[1] else 1024
    set_uniform(prog, "texture_res", float(res))
    if MODES[o.mode] == 4:
        w = 2048
        n = len(face_colors)
        rows = (n + w - 1) // w
        px = np.zeros((rows * w, 3), np.float32)
        px[:n] = face_colors
        tex = ctx.texture((w, rows), 3, px.tobytes(), dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        textures.append(tex)
        tex.use(unit)
        set_uniform(prog, "face_colors", unit)
        set_uniform(prog, "face_width", w)
        unit += 1
    return unit


def bind_lighting(prog, o: RenderOptions, light: Lighting, unit: int) -> int:
    """The image-based lighting, the sun and the display settings; returns the next free texture unit."""
    set_uniform(prog, "specular_f", float(o.specular))
    set_uniform(prog, "exposure", float(o.exposure))
    set_uniform(prog, "tonemap", int(o.tonemap))
    d = np.asarray(o.light.direction, float)
    set_uniform(prog, "light_dir", tuple(d / np.linalg.norm(d)))
    set_uniform(prog, "light_color", tuple(float(c) * o.light.intensity for c in o.light.color))
    if "sh" in prog:
        prog["sh"].write(np.ascontiguousarray(light.sh, np.float32).tobytes())
    spec, lut = lighting_textures(light)
    spec.use(unit)
    set_uniform(prog, "specular_map", unit)
    set_uniform(prog, "spec_max_lod", float(len(light.specular) - 1))
    lut.use(unit + 1)
    set_uniform(prog, "brdf_lut", unit + 1)
    return unit + 2


_LIGHT: dict[tuple[int, str], tuple[object, Lighting]] = {}  # (id(env), cache) -> (weakref, lighting)


def _lighting(env: Environment, cache_dir) -> Lighting:
    """env's lighting, kept in memory while env lives: a sheet's frames share one (and its textures)."""
    import weakref

    key = (id(env), str(cache_dir))
    hit = _LIGHT.get(key)
    if hit is not None and hit[0]() is env:
        return hit[1]
    for k, (ref, _) in list(_LIGHT.items()):
        if ref() is None:
            del _LIGHT[k]
    light = lighting(env, cache_dir)
    _LIGHT[key] = (weakref.ref(env), light)
    return light


def lighting_textures(light: Lighting) -> tuple[object, object]:
    """The prefiltered specular chain and the BRDF table as textures, uploaded once per Lighting."""
    from texprep.render import gl, resources

    def build():
        ctx = gl.context()
        spec, lut = _spec_texture(ctx, light), _lut_texture(ctx, light)
        nbytes = sum(level.size * 4 for level in light.specular) + light.lut.size * 4
        return (spec, lut), [spec, lut], nbytes

    return resources.cached("lighting", (light,), build)


def _lut_texture(ctx, light: Lighting):
    lut = ctx.texture(light.lut.shape[1::-1], light.lut.shape[2], np.ascontiguousarray(light.lut, np.float32).tobytes(), dtype="f4")
    lut.repeat_x = lut.repeat_y = False
    return lut


def _spec_texture(ctx, light: Lighting):
    import moderngl

    base = light.specular[0]
    h, w = base.shape[:2]
    tex = ctx.texture((w, h), 3, np.ascontiguousarray(base, np.float32).tobytes(), dtype="f4")
    tex.build_mipmaps(0, len(light.specular) - 1)  # allocates the chain; levels overwritten below
    for i, level in enumerate(light.specular[1:], start=1):
        tex.write(np.ascontiguousarray(level, np.float32).tobytes(), level=i)
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    tex.repeat_x, tex.repeat_y = True, False
    return tex


def seam_edges(mesh: Mesh) -> np.ndarray:
    """(E, 2) vertex pairs of the UV seams (edges where the two sides' UVs differ)."""
    from texprep.metrics.charts import uv_topology, weld_positions

    topo = uv_topology(mesh.indices, weld_positions(mesh.positions), mesh.uvs)
    return np.stack([topo.seam_a, topo.seam_b], axis=1).astype(np.uint32)


def _draw_seams(ctx, prog, mesh: Mesh, prep: Prepared, vbo) -> None:
    import moderngl

    edges = seam_edges(mesh)
    if not len(edges):
        return
    ibo = ctx.buffer(edges.tobytes())
    vao = ctx.vertex_array(prog, [(vbo, vertex_layout(prog), *vertex_names(prog))], index_buffer=ibo,
                           index_element_size=4)
    prog["mode"].value = 6
    set_uniform(prog, "flat_color", (0.95, 0.1, 0.1))
    ctx.depth_func = "<="  # lines lie on their faces: equal depth still passes
    vao.render(moderngl.LINES)
    ctx.depth_func = "<"
    vao.release()
    ibo.release()
