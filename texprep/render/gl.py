"""The one place that creates the moderngl context and loads the GLSL of ``shaders/``.

Standalone EGL (Mesa llvmpipe without a GPU, the driver's GL where there is one); no EGL is
one InputError line saying what to install. Shaders are found through importlib.resources as
``texprep/shaders`` (a symlink to the top-level ``shaders/`` folder: setuptools copies its
files into the wheel through the package data pattern ``**/*.glsl``, so no build hook is needed).
"""

from __future__ import annotations

import functools
import importlib.resources
from typing import Any

from texprep.errors import InputError

NO_EGL = ("cannot create an OpenGL context through EGL: install libEGL and Mesa "
          "(Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri) or a GPU driver")
COMMON = "common.glsl"  # prepended after the #version line of every fragment shader


@functools.lru_cache(maxsize=1)
def context() -> Any:
    """The process's standalone moderngl context (created once; InputError without EGL)."""
    try:
        import moderngl

        return moderngl.create_standalone_context(backend="egl", require=450)
    except Exception as exc:  # moderngl raises plain Exception when libEGL or a driver is missing
        raise InputError(f"{NO_EGL} ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None


def renderer() -> str:
    """The GL renderer string (recorded beside golden images and in --json)."""
    info = context().info
    return f"{info['GL_RENDERER']} / {info['GL_VERSION']}"


def _shader_dir() -> Any:
    return importlib.resources.files("texprep").joinpath("shaders")


@functools.cache
def shader_source(name: str) -> str:
    """The text of ``shaders/NAME.glsl``; a fragment shader gets common.glsl after its #version."""
    root = _shader_dir()
    text = root.joinpath(f"{name}.glsl").read_text(encoding="utf-8")
    if name.endswith(".frag"):
        first, _, rest = text.partition("\n")
        text = f"{first}\n{root.joinpath(COMMON).read_text(encoding='utf-8')}\n{rest}"
    return text


@functools.cache
def program(vertex: str, fragment: str, defines: tuple[str, ...] = ()) -> Any:
    """A compiled program of two shader files (cached per context); ``defines`` are #define'd in
    the fragment shader: a variant without the branches it does not take (llvmpipe evaluates
    both sides of a uniform branch, texture reads included)."""
    frag = shader_source(fragment)
    if defines:
        first, _, rest = frag.partition("\n")
        frag = "\n".join([first, *(f"#define {d} 1" for d in sorted(defines)), rest])
    return context().program(vertex_shader=shader_source(vertex), fragment_shader=frag)


@functools.cache
def quad() -> Any:
    """A vertex buffer of two triangles covering the screen (for ``quad.vert``)."""
    import numpy as np

    data = np.array([-1, -1, 1, -1, -1, 1, -1, 1, 1, -1, 1, 1], dtype="f4")
    return context().buffer(data.tobytes())
