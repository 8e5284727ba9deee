"""Prepare one model x pack x method (and one environment) for the page, cached by content hash.

An asset is the stage list load -> material -> uv.METHOD -> tangents -> metrics -> export.glb
(texprep.registry.run, the road every command takes); its glb is then read back exactly as
`texprep render` reads a file (texprep.render.job.load_asset, the tangents it adds, the unit
sphere of texprep.render.scene.prepare), and what the renderer would upload is written beside
it: mesh.bin (the vertex and index buffers), the material maps as PNG, per-face heat-map
colours, seam edges and scene.json (uniforms, shader variants, culling, the report's figures).
An environment is its picture and its image-based lighting (SH, prefiltered chain, BRDF table)
as float32 files. Each entry is one folder written whole (texprep.atomic.atomic_dir).
"""

from __future__ import annotations

import functools
import hashlib
import json
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from texprep.errors import InputError
from texprep.view.catalog import SAMPLE_PACK, SAMPLE_TILE_M, Env, Model, Pack

VIEW_VERSION = "2"  # part of every cache key: bump when what is written changes
HEAT = ("stretch", "angle", "area")
LOD_FACES = 40_000  # above this, frames drawn while the mouse moves use a coarser mesh


@functools.lru_cache(maxsize=256)
def _file_digest(path: str, size: int, mtime_ns: int) -> bytes:
    """sha256 of a file's bytes, once per (path, size, mtime): every API request names its asset."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.digest()


def _hash_path(h, path: Path) -> None:
    """File bytes, or a folder's relative names and bytes (sorted), into ``h``."""
    if path.is_file():
        st = path.stat()
        h.update(_file_digest(str(path), st.st_size, st.st_mtime_ns))
        return
    for p in sorted(q for q in path.rglob("*") if q.is_file()):
        h.update(str(p.relative_to(path)).encode() + b"\0")
        _hash_path(h, p)


def asset_key(model: Model, pack: Pack | None, method: str) -> str:
    from texprep import __version__

    h = hashlib.sha256(f"view {VIEW_VERSION} {__version__} {method}\0".encode())
    for what in (model, pack):
        if what is None:
            h.update(b"none\0")
        elif what.path is None:
            h.update(f"sample {what.stem}\0".encode())
        else:
            h.update(b"file\0")
            _hash_path(h, what.path)
    # a glTF names its own texture files: they are part of it
    if model.path is not None and model.path.suffix.lower() == ".gltf":
        _hash_path(h, model.path.parent)
    return h.hexdigest()[:32]


def env_key(env: Env) -> str:
    from texprep.render.env import IBL_VERSION

    h = hashlib.sha256(f"view {VIEW_VERSION} ibl {IBL_VERSION}\0".encode())
    if env.path is None:
        h.update(b"sky\0")
    else:
        _hash_path(h, env.path)
    return h.hexdigest()[:32]


def stages(model: Model, pack: Pack | None, method: str, glb: str) -> list:
    """The asset's stage list (as `texprep unwrap` + the metrics stage; docs/view.md)."""
    from texprep import registry
    from texprep.geometry.unwrap import AS_IS, UnwrapOptions
    from texprep.select import uv_stage

    out = [registry.make("load", path=model.path) if model.path is not None else registry.make("load", sample=model.sample)]
    if pack is not None:
        if pack.path is None:
            out.append(registry.make("material.ingest", sample=SAMPLE_PACK, tile_size_m=SAMPLE_TILE_M))
        else:
            out.append(registry.make("material.ingest", pack=pack.path))
    elif model.gltf:
        out.append(registry.make("material.source", own_uvs=method == AS_IS))
    out.append(uv_stage(UnwrapOptions(method=method), tile_size_given=False))
    out += [registry.make("tangents"), registry.make("metrics", weld="position"),
            registry.make("export.glb", name=glb)]
    return out


def prepare_asset(model: Model, pack: Pack | None, method: str, root: Path,
                  say: Callable[[str], None] = lambda _m: None) -> Path:
    """The cache folder of model x pack x method under ``root`` (made when missing)."""
    from texprep.atomic import atomic_dir

    target = root / "assets" / asset_key(model, pack, method)
    if (target / "scene.json").is_file():
        return target
    from texprep import registry
    from texprep.context import RunContext

    with atomic_dir(target) as tmp, tempfile.TemporaryDirectory(prefix="texprep-view-") as work:
        todo = stages(model, pack, method, "asset.glb")
        done: list = []

        def begun(stage) -> None:
            done.append(stage)
            say(f"stage {len(done)}/{len(todo) + 1}: {stage.name}")

        # ingested packs are shared between entries; a glTF's own maps only live for this job
        cache = root / "packs" if pack is not None else Path(work)
        ctx = RunContext(out_dir=tmp, name_template="asset.glb", cache_dir=cache, label=model.stem)
        prepared = registry.run(todo, None, ctx, on_stage=begun)
        say(f"stage {len(todo) + 1}/{len(todo) + 1}: buffers")
        write_buffers(tmp, tmp / "asset.glb", Path(work), prepared)
    return target


def _with_tangents(asset):
    """texprep.render.scene.with_tangents without its GPU-side cache (this runs off the GL thread)."""
    from texprep.render.scene import draw_parts

    mesh = asset.mesh
    if mesh.tangents is not None or mesh.uvs is None:
        return asset
    if not any(m is not None and m.get("normal") is not None for _, _, m in draw_parts(asset)):
        return asset
    from texprep.geometry.io import smooth_normals
    from texprep.geometry.tangents import compute_tangents

    normals = mesh.normals if mesh.normals is not None else smooth_normals(mesh.positions, mesh.indices)
    return asset.replace(mesh=compute_tangents(mesh.replace(normals=normals)))


def _png(path: Path, px: np.ndarray) -> str:
    from PIL import Image

    Image.fromarray(np.ascontiguousarray(px)).save(path, format="PNG", compress_level=1)
    return path.name


def load_for_render(glb: Path, work: Path):
    """The glb as `texprep render` draws it: its materials and the tangents a normal map needs."""
    from texprep.render.job import load_asset

    return _with_tangents(load_asset(glb, work))


def write_buffers(folder: Path, glb: Path, work: Path, prepared) -> dict[str, Any]:
    """mesh.bin, maps, heat colours, seams and scene.json of ``glb`` into ``folder``."""
    from texprep.render.heatmap import SCALES, face_colors
    from texprep.render.scene import (
        _map_pixels,
        _material_maps,
        closed_outward,
        draw_parts,
        emissive_factor,
        gltf_fields,
        occlusion1_texture,
        prepare,
        seam_edges,
    )
    from texprep.transfer.ao import AO_ROLE

    asset = load_for_render(glb, work)
    mesh = asset.mesh
    prep = prepare(mesh)
    with open(folder / "mesh.bin", "wb") as f:
        f.write(prep.vertices.tobytes())
        f.write(prep.indices.tobytes())
        if mesh.uvs1 is not None:  # TEXCOORD_1 after the indices: a baked AO reads it (stage bake.ao)
            f.write(mesh.uvs1.astype(np.float32).tobytes())
    names: dict[int, dict] = {}  # id(material) -> its maps' file names
    parts = []
    for i, (first, count, material) in enumerate(draw_parts(asset)):
        if id(material) not in names:
            maps = _material_maps(material)
            if occlusion1_texture(asset.replace(material=material)) is not None:
                maps["occlusion1_map"] = (_map_pixels(material.get(AO_ROLE)), False)
            names[id(material)] = {u: {"file": _png(folder / f"m{len(names)}_{u}.png", px), "srgb": srgb}
                                   for u, (px, srgb) in maps.items()}
        maps = names[id(material)]
        pbr = gltf_fields(material).get("pbr", {})
        emissive = emissive_factor(material)
        defines = [d for d, n in (("ALBEDO_MAP", "albedo_map"), ("ARM_MAP", "arm_map")) if n in maps]
        if "normal_map" in maps and mesh.tangents is not None:
            defines.append("NORMAL_MAP")
        if "emissive_map" in maps and any(emissive):
            defines.append("EMISSIVE_MAP")
        if "occlusion1_map" in maps:
            defines.append("OCCLUSION1_MAP")
        parts.append({"index": i, "first": int(first), "count": int(count), "maps": maps, "defines": defines,
                      "base_color": [float(c) for c in pbr.get("baseColorFactor", (1, 1, 1, 1))],
                      "metallic_f": float(pbr.get("metallicFactor", 1.0)),
                      "roughness_f": float(pbr.get("roughnessFactor", 1.0)), "emissive_f": list(emissive)})
    aspect = float(prepared.meta.get("texel_aspect", 1.0))
    heat = {}
    if mesh.uvs is not None:
        for metric in HEAT:
            (folder / f"faces_{metric}.bin").write_bytes(face_colors(mesh, metric, aspect).astype(np.float32).tobytes())
            lo, hi, cmap, label = SCALES[metric]
            heat[metric] = {"file": f"faces_{metric}.bin", "lo": lo, "hi": hi, "label": label,
                            "ramp": _ramp(metric)}
        (folder / "seams.bin").write_bytes(seam_edges(mesh).astype(np.uint32).tobytes())
    lod = motion_faces(prep.vertices[:, :3], prep.indices.reshape(-1, 3)) if mesh.n_faces > LOD_FACES else None
    if lod is not None:
        (folder / "lod.bin").write_bytes(lod.astype(np.uint32).tobytes())
    material = asset.material
    res = material.resolution[1] if material is not None and material.resolution[1] else 1024
    scene = {
        "vertices": int(len(prep.vertices)), "indices": int(len(prep.indices)), "faces": int(mesh.n_faces),
        "has_uv": prep.has_uv, "has_tangent": prep.has_tangent, "uv1": mesh.uvs1 is not None, "cull": closed_outward(mesh),
        "texture_res": float(res), "parts": parts, "normal_maps": parts[0]["maps"] if parts else {},
        "heat": heat, "seams": "seams.bin" if mesh.uvs is not None else None,
        "lod": {"file": "lod.bin", "indices": int(lod.size)} if lod is not None else None,
        "glb": glb.name, "metrics": prepared.meta.get("metrics"),
        "method": prepared.meta.get("method"), "seam_vertices": prepared.meta.get("seam_vertices"),
        "texel_aspect": aspect, "material": material.name if material is not None else None,
    }
    (folder / "scene.json").write_text(json.dumps(scene, indent=1))
    return scene


def motion_faces(pos: np.ndarray, faces: np.ndarray, target: int = LOD_FACES // 4) -> np.ndarray | None:
    """Faces of a coarser mesh for the frames drawn while the mouse moves: vertex clustering on a
    grid (each cell's first vertex stands for the cell), over the same vertex buffer. The finest
    grid of 256, 192, ... 32 cells across with at most ``target`` faces; None when none is."""
    for k in (256, 192, 128, 96, 64, 48, 32):
        cell = np.floor((pos + 1.0) * (k / 2)).astype(np.int64).clip(0, k - 1)
        _, first, inverse = np.unique(cell[:, 0] * k * k + cell[:, 1] * k + cell[:, 2], return_index=True,
                                      return_inverse=True)
        f = first[inverse.ravel()][faces]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
        f = np.unique(f, axis=0)  # one face per corner triple (same order: the winding is kept)
        if len(f) <= target:
            return f.ravel() if len(f) else None
    return None


def _ramp(metric: str, n: int = 16) -> list[str]:
    """CSS colours of the metric's scale, low to high (the page's colour bar)."""
    from texprep.render.heatmap import SCALES, colors

    lo, hi, _, _ = SCALES[metric]
    return ["#{:02x}{:02x}{:02x}".format(*tuple(int(c * 255 + 0.5) for c in rgb)) for rgb in colors(np.linspace(lo, hi, n), metric)]


def load_env(env: Env):
    from texprep.render.env import load_environment, sky_environment

    return sky_environment() if env.path is None else load_environment(env.path)


def prepare_env(env: Env, root: Path, say: Callable[[str], None] = lambda _m: None) -> Path:
    """The cache folder of ``env``: bg.f32, spec{i}.f32, lut.f32, env.json. Needs the GL thread."""
    from texprep.atomic import atomic_dir
    from texprep.render.env import lighting

    target = root / "envs" / env_key(env)
    if (target / "env.json").is_file():
        return target
    say("loading the environment")
    environment = load_env(env)
    say("prefiltering its lighting")
    light = lighting(environment, root / "ibl")
    with atomic_dir(target) as tmp:
        (tmp / "bg.f32").write_bytes(np.ascontiguousarray(environment.pixels, np.float32).tobytes())
        for i, level in enumerate(light.specular):
            (tmp / f"spec{i}.f32").write_bytes(np.ascontiguousarray(level, np.float32).tobytes())
        (tmp / "lut.f32").write_bytes(np.ascontiguousarray(light.lut, np.float32).tobytes())
        doc = {"name": environment.name, "bg": list(environment.pixels.shape[:2]),
               "specular": [list(level.shape[:2]) for level in light.specular],
               "lut": list(light.lut.shape[:2]), "sh": np.asarray(light.sh, float).ravel().tolist()}
        (tmp / "env.json").write_text(json.dumps(doc))
    return target


def check_method(method: str, methods: tuple[str, ...]) -> None:
    if method not in methods:
        raise InputError(f"unknown method {method!r}; choose from {', '.join(methods)}")
