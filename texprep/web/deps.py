"""The web extra's libraries, imported where used with an error naming the extra (trimesh style)."""

from __future__ import annotations

from types import ModuleType

from texprep.errors import InputError

EXTRA_HINT = "pip install 'texprep[web]'"


def meshoptimizer() -> ModuleType:
    """The ``meshoptimizer`` package (PyPI, a ctypes binding of zeux/meshoptimizer 0.22)."""
    try:
        import meshoptimizer as mo
    except ImportError as exc:
        raise InputError(f"EXT_meshopt_compression needs the meshoptimizer package ({EXTRA_HINT}): {exc}") from None
    return mo


def meshopt_lib():
    """The loaded meshoptimizer shared library, for the calls its Python layer does not wrap."""
    meshoptimizer()
    from meshoptimizer._loader import lib

    return lib


def pillow_codec(fmt: str) -> None:
    """Refuse early when Pillow was built without the WebP or AVIF codec."""
    from PIL import features

    if not features.check(fmt):
        raise InputError(f"this Pillow has no {fmt.upper()} codec; install one with it ({EXTRA_HINT})")
