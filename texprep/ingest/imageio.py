"""OpenImageIO reads and writes with a pixel limit checked from the header before decoding."""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio

from texprep.errors import InputError, TexprepError
from texprep.gltf.gather import WEB_JPEG, jpeg_frame
from texprep.images import MAX_PIXELS, check_pixels

DEFAULT_MAX_PIXELS = MAX_PIXELS  # texprep.images: one budget for every image texprep decodes
DEFAULT_MAX_MEMORY = 8 << 30  # peak bytes one ingest may hold (budget.py): a third of 24 GB

_BITS = {"uint8": 8, "uint16": 16, "half": 16, "float": 32, "double": 32}


@dataclass(frozen=True)
class ImageInfo:
    """Header facts of one image file (read from the file, never from its name)."""

    width: int
    height: int
    channels: int
    bit_depth: int
    is_float: bool
    format: str  # OpenImageIO format name: "png", "jpeg", "openexr", ...
    jpeg_frame: tuple[int, int, int] | None = None  # JPEG (SOF marker, precision, components)

    @property
    def lossless(self) -> bool:
        return self.format not in ("jpeg", "webp")

    @property
    def web_jpeg(self) -> bool:
        """A JPEG that glTF viewers decode as stored (OIIO turns CMYK into 3 channels: not this)."""
        return self.format == "jpeg" and self.jpeg_frame in WEB_JPEG

    @property
    def pixels(self) -> int:
        return self.width * self.height


_fd_lock = threading.Lock()
_fd_state: dict[str, Any] = {"depth": 0, "saved": -1, "tmp": None}


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Swallow what C libraries (libpng, libjpeg) print on fd 2; yield it for the error text.

    fd 2 is process-wide, so concurrent readers share one redirect: the first one in installs
    it and the last one out restores the real stderr.
    """
    out: list[str] = []
    with _fd_lock:
        st = _fd_state
        if st["depth"] == 0:
            try:
                st["saved"] = os.dup(2)
            except OSError:  # no fd 2 (embedded interpreters): nothing to capture
                st["saved"] = -1
            else:
                st["tmp"] = tempfile.TemporaryFile()
                os.dup2(st["tmp"].fileno(), 2)
        st["depth"] += 1
    try:
        yield out
    finally:
        with _fd_lock:
            st["depth"] -= 1
            tmp = st["tmp"]
            if tmp is not None:
                out.append(os.pread(tmp.fileno(), 1 << 16, 0).decode("utf-8", "replace").strip())
            if st["depth"] == 0 and st["saved"] >= 0:
                os.dup2(st["saved"], 2)
                os.close(st["saved"])
                st["saved"], st["tmp"] = -1, None
                tmp.close()


def _first_line(*texts: str) -> str:
    for text in texts:
        for line in (text or "").splitlines():
            if line.strip():
                return line.strip()
    return "unreadable image"


def check_complete(path: Path, fmt: str) -> None:
    """Refuse files cut short: libjpeg pads a truncated JPEG with grey instead of failing."""
    size = path.stat().st_size
    with path.open("rb") as fh:
        if fmt == "jpeg":
            fh.seek(max(0, size - 4096))
            if b"\xff\xd9" not in fh.read():  # EOI never occurs inside entropy-coded data
                raise InputError("truncated JPEG (no end-of-image marker)", path)
        elif fmt == "png":
            fh.seek(8)
            while True:  # walk the chunk headers up to IEND without inflating anything
                head = fh.read(8)
                if len(head) < 8:
                    raise InputError("truncated PNG (no IEND chunk)", path)
                length = int.from_bytes(head[:4], "big")
                if head[4:8] == b"IEND":
                    return
                if fh.seek(length + 4, os.SEEK_CUR) > size:
                    raise InputError("truncated PNG (chunk runs past the end of the file)", path)


def _jpeg_frame(path: Path) -> tuple[int, int, int] | None:
    with path.open("rb") as fh:  # APPn segments (EXIF, ICC) come first, each at most 64 kB
        return jpeg_frame(fh.read(1 << 20))


@contextlib.contextmanager
def _utf8_name(path: Path) -> Iterator[str]:
    """A name OpenImageIO can take for ``path``: its own, or a UTF-8 symlink to it when the file's
    name is not valid UTF-8 (OIIO's Python binding refused it: TypeError, issue 22 B14)."""
    name = str(path)
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        pass
    else:
        yield name
        return
    with tempfile.TemporaryDirectory(prefix="texprep-name-") as tmp:
        link = os.path.join(tmp, "image" + "".join(c for c in path.suffix if c.isascii()))
        os.symlink(os.path.abspath(os.fsencode(path)), os.fsencode(link))
        yield link  # the file is opened (and stays open) before the link goes


def _open(path: Path, max_pixels: int) -> tuple[Any, ImageInfo]:
    """An open ImageInput and the header facts, after every check a decode must pass."""
    with _captured_stderr() as noise, _utf8_name(path) as name:
        inp = oiio.ImageInput.open(name)
        err = "" if inp is not None else oiio.geterror()
    if inp is None:
        raise InputError(f"cannot read image header: {_first_line(err, *noise)}", path)
    try:
        spec = inp.spec()
        fmt = inp.format_name()
        info = ImageInfo(
            width=spec.width,
            height=spec.height,
            channels=spec.nchannels,
            bit_depth=_BITS.get(str(spec.format), 32),
            is_float=str(spec.format) in ("half", "float", "double"),
            format=fmt,
            jpeg_frame=_jpeg_frame(path) if fmt == "jpeg" else None,
        )
        if info.width <= 0 or info.height <= 0 or info.channels <= 0:
            raise InputError(f"image header says {info.width}x{info.height}x{info.channels}", path)
        check_pixels(info.width, info.height, path, "image", max_pixels)
        check_complete(path, info.format)
    except BaseException:
        inp.close()
        raise
    return inp, info


def probe(path: str | Path, max_pixels: int = DEFAULT_MAX_PIXELS) -> ImageInfo:
    """Read the header only; refuse unreadable files and images over ``max_pixels``."""
    inp, info = _open(Path(path), max_pixels)
    inp.close()
    return info


def read(
    path: str | Path, max_pixels: int = DEFAULT_MAX_PIXELS, channels: int | None = None
) -> tuple[np.ndarray, ImageInfo]:
    """Decode to (H, W, C) in the native type: uint8, uint16 or float32.

    ``channels`` reads only the first that many (an ARM source needs channel 0 only, which
    saves memory); ``info`` still describes the whole file. The header checked is the one
    decoded: one open of the file (opening is a real share of a small decode).
    """
    path = Path(path)
    inp, info = _open(path, max_pixels)
    want = "float" if info.is_float else ("uint16" if info.bit_depth == 16 else "uint8")
    n = info.channels if channels is None else max(1, min(channels, info.channels))
    with _captured_stderr() as noise:
        try:
            pixels = inp.read_image(0, 0, 0, n, want)
            err = inp.geterror() if (pixels is None or inp.has_error) else ""
        finally:
            inp.close()
    if pixels is None or err:
        raise InputError(f"cannot decode image: {_first_line(err, *noise)}", path)
    arr = np.asarray(pixels).reshape(info.height, info.width, n)
    return arr, info


def write(path: str | Path, pixels: np.ndarray, *, compression: int = 6) -> Path:
    """Write (H, W, C) uint8/uint16 as PNG or float32 as EXR, chosen by ``path``'s suffix."""
    path = Path(path)
    arr = np.ascontiguousarray(pixels if pixels.ndim == 3 else pixels[..., None])
    fmt = {np.dtype(np.uint8): "uint8", np.dtype(np.uint16): "uint16"}.get(arr.dtype, "float")
    spec = oiio.ImageSpec(arr.shape[1], arr.shape[0], arr.shape[2], fmt)
    if path.suffix.lower() == ".png":
        spec.attribute("png:compressionLevel", compression)
    elif path.suffix.lower() == ".exr":
        spec.attribute("compression", "zip")
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec):
        raise TexprepError(f"cannot write image: {oiio.geterror() or 'no writer'}", path)
    try:
        ok = out.write_image(arr if fmt != "float" else arr.astype(np.float32))
        if not ok:
            raise TexprepError(f"cannot write image: {out.geterror()}", path)
    finally:
        out.close()
    return path
