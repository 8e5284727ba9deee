"""Library errors name parameters (``tile_size``); each command maps them to its flags here."""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager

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
