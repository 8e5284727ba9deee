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
