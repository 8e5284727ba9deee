"""Library errors name parameters (``tile_size``); each command maps them to its flags here."""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager

import typer

from texprep.errors import InputError


def to_flags(message: str, flags: Mapping[str, str]) -> str:
    """``message`` with each parameter name of ``flags`` (a whole word) replaced by its flag."""
    if not flags:
        return message
    names = sorted(flags, key=len, reverse=True)  # longest first: tile_size_m before tile_size
    edge = r"\w\-'\"./"  # not part of a longer word, a quoted value or a file name
    pattern = re.compile(rf"(?<![{edge}])(" + "|".join(map(re.escape, names)) + rf")(?![{edge}])")
    return pattern.sub(lambda m: flags[m.group(1)], message)


@contextmanager
def flag_errors(flags: Mapping[str, str]) -> Iterator[None]:
    """Re-raise an InputError from the block with its parameter names spelled as this command's flags."""
    try:
        yield
    except InputError as exc:
        text = to_flags(exc.message, flags)
        if text == exc.message:
            raise
        raise InputError(text, exc.path) from None


# --- the options several commands share, declared once (each command gives its own help) ----


def output(default, help: str, aliases: tuple[str, ...] = ()):  # noqa: A002 - typer's own parameter name
    """``--output/-o``: the file or folder a command writes (``aliases``: older spellings)."""
    return typer.Option(default, "--output", "-o", *aliases, help=help)


def overwrite(help: str = "Replace an existing output that texprep cannot prove it wrote (never an input, never through a symlink; docs/safety.md)."):  # noqa: A002
    """``--overwrite``: replace what texprep cannot prove its own (docs/safety.md)."""
    return typer.Option(False, "--overwrite", help=help)


def as_json(help: str = "Print the summary as JSON."):  # noqa: A002
    """``--json``: print the command's summary document instead of its lines."""
    return typer.Option(False, "--json", help=help)


def pack(help: str):  # noqa: A002
    """``--pack``: a texture pack, raw (folder or .zip) or ingested."""
    return typer.Option(None, "--pack", help=help)


def env(help: str):  # noqa: A002
    """``--env``: an environment map (.hdr/.exr or a cubemap folder); None: the generated sky."""
    return typer.Option(None, "--env", help=help)


def tile_size(help: str = "World units one texture tile covers (default: pack's tile size, else 1.0)."):  # noqa: A002
    """``--tile-size``: world units one texture tile covers."""
    return typer.Option(None, "--tile-size", help=help)


def method(default: str, help: str):  # noqa: A002
    """``--method/-m``: the UV method (texprep.geometry.unwrap.METHOD_CHOICES)."""
    return typer.Option(default, "--method", "-m", help=help)


# --- the web output's flags (docs/web.md), shared by `texprep optimize` and the --web of
# unwrap / bake / transfer; None = not given (the WebOptions default)

WEB_FLAGS = {"meshopt": "--meshopt", "quantize": "--quantize", "textures": "--textures",
             "max_texture": "--max-texture", "lod": "--lod"}


def web(help: str = "Write the web-ready glb (stage export.web: meshopt, KHR_mesh_quantization, WebP; docs/web.md) as the output."):  # noqa: A002
    """``--web``: end the stage list in export.web (every web option at its default)."""
    return typer.Option(False, "--web", help=help)


def meshopt(help: str = "Web output: EXT_meshopt_compression streams (meshoptimizer); default on."):  # noqa: A002
    """``--meshopt/--no-meshopt``."""
    return typer.Option(None, "--meshopt/--no-meshopt", help=help)


def quantize(default: bool | None = None, help: str = "Web output: KHR_mesh_quantization (16-bit positions and UVs, 8-bit normals and tangents); default on."):  # noqa: A002
    """``--quantize/--no-quantize``."""
    return typer.Option(default, "--quantize/--no-quantize", help=help)


def textures(help: str = "Web output's textures: webp (EXT_texture_webp) | avif (EXT_texture_avif) | png | keep; default webp."):  # noqa: A002
    """``--textures``."""
    return typer.Option(None, "--textures", help=help)


def max_texture(default: int | None = None, help: str = "Web output: longest texture side in pixels (resized in linear light, power-of-two sides)."):  # noqa: A002
    """``--max-texture``."""
    return typer.Option(default, "--max-texture", help=help)


def lod(help: str = "Web output: simplified levels as ratios of the triangles, e.g. 0.5,0.25 (MSFT_lod)."):  # noqa: A002
    """``--lod``."""
    return typer.Option(None, "--lod", help=help)


def web_options(web: bool, *, own: bool = True, meshopt: bool | None = None, quantize: bool | None = None,
                textures: str | None = None, max_texture: int | None = None, lod: str | None = None,
                **more):
    """The WebOptions the flags ask for, or None for no web output. A web-only flag given
    (``meshopt``, ``textures``, ``lod``) turns the web output on as ``web`` does, and so do
    ``quantize`` / ``max_texture`` where they are the web output's own (``own``; bake's are the
    plain glb's too). ``more``: other WebOptions fields, as they are (``texprep optimize``)."""
    from texprep.web.options import WebOptions, parse_lod

    given = {k: v for k, v in {"meshopt": meshopt, "textures": textures, "lod": parse_lod(lod) or None,
                               "quantize": quantize, "max_texture": max_texture}.items() if v is not None}
    if not (web or {"meshopt", "textures", "lod"} & set(given) or (own and given)):
        return None
    return WebOptions(**given, **more)
def bake_ao(help: str = "Bake the model's own ambient occlusion (contact shadows) onto a second, non-overlapping UV set (TEXCOORD_1) as its occlusion map (docs/bake.md)."):  # noqa: A002
    """``--bake-ao``: stage bake.ao in the command's list (opt-in)."""
    return typer.Option(False, "--bake-ao", help=help)


def ao_rays(help: str = "--bake-ao: directions per hemisphere (twice as many depth maps over the sphere)."):  # noqa: A002
    return typer.Option(64, "--ao-rays", help=help)


def ao_distance(help: str = "--bake-ao: occluders farther than this (model units) cast no occlusion (default: all)."):  # noqa: A002
    return typer.Option(None, "--ao-distance", help=help)


AO_FLAGS = {"rays": "--ao-rays", "distance": "--ao-distance"}  # bake.ao's options as the commands' flags


def ao_options(on: bool, rays: int, distance: float | None) -> dict | None:
    """bake.ao's options from the three flags; None when ``--bake-ao`` is not given."""
    return {"rays": rays, "distance": distance} if on else None
