"""Headless rendering on moderngl/EGL: PBR previews, analysis views, screen-space distortion.

See docs/render.md. Nothing here is imported by ``import texprep``: the GL context is made on
first use (texprep.render.gl).
"""
