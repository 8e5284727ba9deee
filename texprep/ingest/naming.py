"""File-name vocabulary: which map a file holds, parsed from the right of its name.

The vocabulary is the data table ``MAP_TOKENS``; the parser only knows three name shapes:
Poly Haven ``<slug>_<map>_<res>``, ambientCG ``<ID>_<RES>[-<FMT>]_<Map>`` and generic
``[<slug>_]<map>``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import PurePosixPath

# role -> (colour space, kind). kind decides how a map is written (see writer.py).
ROLES: dict[str, tuple[str, str]] = {
    "albedo": ("srgb", "color"),
    "normal": ("linear", "normal"),
    "roughness": ("linear", "data"),
    "metalness": ("linear", "data"),
    "ao": ("linear", "data"),
    "arm": ("linear", "arm"),
    "displacement": ("linear", "displacement"),
    "bump": ("linear", "extra"),
    "specular": ("linear", "extra"),
    "opacity": ("linear", "extra"),
    "mask": ("linear", "extra"),
    "emission": ("srgb", "extra"),
    "translucency": ("srgb", "extra"),
    "id": ("srgb", "extra"),
}

# (lower-case name token, role, normal convention the token promises or None)
MAP_TOKENS: tuple[tuple[str, str, str | None], ...] = (
    # base colour
    ("diff", "albedo", None),
    ("diffuse", "albedo", None),
    ("col", "albedo", None),
    ("color", "albedo", None),
    ("colour", "albedo", None),
    ("albedo", "albedo", None),
    ("basecolor", "albedo", None),
    ("base_color", "albedo", None),
    ("basecolour", "albedo", None),
    # normals: an explicit convention, or None = guess (default gl, see pack.py)
    ("nor_gl", "normal", "gl"),
    ("nor_dx", "normal", "dx"),
    ("normal_gl", "normal", "gl"),
    ("normal_dx", "normal", "dx"),
    ("normalgl", "normal", "gl"),
    ("normaldx", "normal", "dx"),
    ("normal", "normal", None),
    ("nor", "normal", None),
    ("nrm", "normal", None),
    # data maps
    ("rough", "roughness", None),
    ("roughness", "roughness", None),
    ("metal", "metalness", None),
    ("metallic", "metalness", None),
    ("metalness", "metalness", None),
    ("ao", "ao", None),
    ("ambientocclusion", "ao", None),
    ("ambient_occlusion", "ao", None),
    ("occlusion", "ao", None),
    ("arm", "arm", None),
    ("orm", "arm", None),
    ("disp", "displacement", None),
    ("displacement", "displacement", None),
    ("height", "displacement", None),
    # passthrough extras
    ("bump", "bump", None),
    ("spec", "specular", None),
    ("specular", "specular", None),
    ("alpha", "opacity", None),
    ("opacity", "opacity", None),
    ("mask", "mask", None),
    ("emission", "emission", None),
    ("emissive", "emission", None),
    ("translucent", "translucency", None),
    ("translucency", "translucency", None),
    ("id", "id", None),
)

_TOKENS = {tok: (role, conv) for tok, role, conv in MAP_TOKENS}
_MAX_MAP_TOKENS = max(tok.count("_") + 1 for tok, _, _ in MAP_TOKENS)
_PH_RES = re.compile(r"^\d+(k|px)$", re.IGNORECASE)  # Poly Haven "1k", "2k"; also "256px"
_ACG_RES = re.compile(r"^\d+k(-[a-z0-9]+)?$", re.IGNORECASE)  # ambientCG "1K" or "1K-JPG"
_CAMEL = re.compile(r"(?<=[a-z0-9])(?=[A-Z])")  # "NormalGL" -> "Normal_GL"

IMAGE_EXTS = frozenset({".png", ".jpg", ".jpeg", ".exr", ".tif", ".tiff", ".tga", ".bmp", ".webp", ".hdr"})
LOSSY_EXTS = frozenset({".jpg", ".jpeg", ".webp"})


@dataclass(frozen=True)
class NameMatch:
    """What a file name says: slug (material name), role, promised convention, res label."""

    slug: str
    role: str
    convention: str | None
    res_label: str | None
    style: str  # "polyhaven", "ambientcg" or "generic"


def _map_suffix(tokens: list[str]) -> tuple[int, str, str | None] | None:
    """Longest run of trailing tokens that is a map name: (count, role, convention)."""
    for n in range(min(_MAX_MAP_TOKENS, len(tokens)), 0, -1):
        key = "_".join(tokens[-n:]).lower()
        if key in _TOKENS:
            return (n, *_TOKENS[key])
        camel = _CAMEL.sub("_", "_".join(tokens[-n:])).lower()  # ambientCG "NormalGL"
        if camel in _TOKENS:
            return (n, *_TOKENS[camel])
    return None


def parse_name(filename: str) -> NameMatch | None:
    """Recognise a map from its file name, or None when the name says nothing we know."""
    p = PurePosixPath(filename)
    if p.suffix.lower() not in IMAGE_EXTS:
        return None
    tokens = [t for t in re.split(r"[_\s]+", p.stem) if t]
    if not tokens:
        return None
    # Poly Haven: <slug>_<map>_<res>
    if len(tokens) >= 2 and _PH_RES.match(tokens[-1]):
        hit = _map_suffix(tokens[:-1])
        if hit:
            n, role, conv = hit
            return NameMatch("_".join(tokens[: -1 - n]), role, conv, tokens[-1].lower(), "polyhaven")
    # ambientCG: <ID>_<RES>[-<FMT>]_<Map>
    hit = _map_suffix(tokens[-1:])
    if hit and len(tokens) >= 3 and _ACG_RES.match(tokens[-2]):
        _, role, conv = hit
        res = tokens[-2].split("-")[0].lower()
        return NameMatch("_".join(tokens[:-2]), role, conv, res, "ambientcg")
    # generic: [<slug>_]<map>[_<res>], also "slug-map-2k"
    dashed = [t for tok in tokens for t in tok.split("-") if t]
    res = None
    if len(dashed) >= 2 and _PH_RES.match(dashed[-1]):
        res, dashed = dashed[-1].lower(), dashed[:-1]
    hit = _map_suffix(dashed)
    if hit:
        n, role, conv = hit
        return NameMatch("_".join(dashed[:-n]), role, conv, res, "generic")
    return None
