"""A render's frames written as one output: every PNG (and a turntable's animated WebP) stamped
with texprep's proof (texprep/image_record.py), so a rerun may replace them, and moved in
together through texprep.atomic.atomic_files: a full disk leaves no frame behind (issue 22, B17)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from texprep.render.sheet import PNG_LEVEL

COMMAND = "render"


def png_bytes(image: np.ndarray, command: str = COMMAND) -> bytes:
    from PIL import Image

    from texprep.image_record import stamp

    buf = io.BytesIO()
    Image.fromarray(np.asarray(image)).save(buf, format="PNG", compress_level=PNG_LEVEL)
    return stamp(buf.getvalue(), command)


def webp_bytes(images: list[np.ndarray], fps: float = 12.0, command: str = COMMAND) -> bytes:
    from PIL import Image

    from texprep.image_record import stamp

    pics = [Image.fromarray(np.asarray(i)) for i in images]
    buf = io.BytesIO()
    pics[0].save(buf, format="WEBP", save_all=True, append_images=pics[1:], duration=int(1000 / fps), loop=0,
                 lossless=True)
    return stamp(buf.getvalue(), command)


def write_frames(pngs: list[Path], images: list[np.ndarray], webp: Path | None = None) -> list[Path]:
    """Write ``images`` to ``pngs`` (and all of them to the animated ``webp``), whole or not at all."""
    from texprep.atomic import atomic_files

    if len(pngs) != len(images):
        raise ValueError("one image per PNG")
    targets = [*pngs, *([webp] if webp is not None else [])]
    with atomic_files(targets) as tmps:
        for tmp, image in zip(tmps, images, strict=False):
            tmp.write_bytes(png_bytes(image))
        if webp is not None:
            tmps[-1].write_bytes(webp_bytes(images))
    return [Path(t) for t in targets]
