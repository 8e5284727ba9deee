"""material.json: build it from a written plan, and turn it back into a MaterialPack.

A manifest is input like any other: every field is checked before use, and every file it names
must resolve (symlinks followed) to a regular file inside the pack folder.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path, PurePosixPath
from typing import Any

from texprep.errors import InputError
from texprep.ingest.hashing import FORMAT, sha256_file
from texprep.types import MaterialPack, TextureMap

MANIFEST_NAME = "material.json"
MAX_MANIFEST_BYTES = 16 << 20  # a real manifest is a few kB; refuse to parse a huge file
MAX_MAPS = 64  # a material has a dozen roles at most
MAX_SIDE = 1 << 20  # no texture side is a million pixels: larger "sizes" are hostile or broken
CORE_ROLES = ("albedo", "normal", "arm", "displacement")
GLTF_DEFAULTS = {"albedo": [1.0, 1.0, 1.0, 1.0], "normal": [0.5, 0.5, 1.0], "ao": 1.0,
                 "roughness": 1.0, "metalness": 0.0}  # glTF's own defaults for absent maps
_SHA256 = re.compile(r"[0-9a-f]{64}")


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a JSON number")


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of an ingested folder, or None when there is none (a raw pack)."""
    path = folder / MANIFEST_NAME
    if not path.exists():
        return None
    if not path.is_file():
        raise InputError(f"{MANIFEST_NAME} is not a regular file", path)
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_MANIFEST_BYTES + 1)
        if len(raw) > MAX_MANIFEST_BYTES:
            raise ValueError(f"larger than {MAX_MANIFEST_BYTES} bytes")
        data = json.loads(raw.decode("utf-8"), parse_constant=_no_constant)
    except (OSError, ValueError, RecursionError) as exc:  # RecursionError: [[[[... nesting
        raise InputError(f"unreadable manifest: {exc}", path) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(data.get("maps"), dict):
        raise InputError(f"not a {FORMAT} manifest", path)
    return data


def contained_file(root: Path, name: Any, where: Path | str) -> Path:
    """``root / name`` when ``name`` is a relative path that stays (after symlinks) inside root.

    Refuses absolute names, drive letters, backslashes, '..', symlinks that leave ``root`` and
    anything that is not a regular file, so a manifest cannot point at files elsewhere on disk.
    """
    if not isinstance(name, str) or not name or "\\" in name or "\0" in name:
        raise InputError(f"map file must be a relative file name, got {_short(name)}", where)
    pure = PurePosixPath(name)
    if pure.is_absolute() or ".." in pure.parts or (len(name) > 1 and name[1] == ":"):
        raise InputError(f"map file {_short(name)} is outside the pack folder (absolute or '..')", where)
    path = root / pure
    try:
        real, base = path.resolve(strict=True), root.resolve(strict=True)
    except (OSError, RuntimeError):  # missing, dangling symlink or a symlink loop
        raise InputError(f"map file {_short(name)} does not exist", where) from None
    if real != base and base not in real.parents:
        raise InputError(f"map file {_short(name)} resolves through a symlink to {real}, outside the pack folder; refused", where)
    if not real.is_file():
        raise InputError(f"map file {_short(name)} is not a regular file", where)
    return path


def _int(entry: dict, key: str, where: str, path: Path, lo: int = 1, hi: int = MAX_SIDE) -> int:
    v = entry.get(key)
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        raise InputError(f"{where}.{key} must be an integer in [{lo}, {hi}], got {_short(v)}", path)
    return v


def _short(value: Any) -> str:
    text = repr(value) if not isinstance(value, int) or abs(value) < 10**12 else f"a {len(str(value))}-digit number"
    return text if len(text) <= 60 else text[:57] + "..."


def _str(entry: dict, key: str, where: str, path: Path, allowed: tuple[str, ...] | None = None) -> str:
    v = entry.get(key)
    if not isinstance(v, str) or (allowed is not None and v not in allowed):
        want = " or ".join(allowed) if allowed else "a string"
        raise InputError(f"{where}.{key} must be {want}, got {_short(v)}", path)
    return v


def _map_entry(folder: Path, role: Any, e: Any, mpath: Path) -> TextureMap:
    where = f"maps.{role}"
    if not isinstance(role, str) or not isinstance(e, dict):
        raise InputError(f"{where} must be an object", mpath)
    sha = _str(e, "sha256", where, mpath)
    if not _SHA256.fullmatch(sha):
        raise InputError(f"{where}.sha256 must be 64 lowercase hex digits, got {_short(sha)}", mpath)
    sources = e.get("sources", [])
    if not isinstance(sources, list) or not all(isinstance(s, dict) and isinstance(s.get("file"), str) for s in sources):
        raise InputError(f"{where}.sources must be a list of objects with a 'file' name", mpath)
    conv = e.get("normal_convention")
    if conv not in (None, "gl", "dx"):
        raise InputError(f"{where}.normal_convention must be gl, dx or null, got {_short(conv)}", mpath)
    return TextureMap(
        role=role, path=contained_file(folder, e.get("file"), mpath), width=_int(e, "width", where, mpath),
        height=_int(e, "height", where, mpath), channels=_int(e, "channels", where, mpath, hi=64),
        bit_depth=_int(e, "bit_depth", where, mpath, hi=64),
        colorspace=_str(e, "colorspace", where, mpath, ("srgb", "linear")),
        source="+".join(s["file"] for s in sources), sha256=sha, normal_convention=conv,
    )


def _tile_size(manifest: dict, mpath: Path) -> float | None:
    tile = manifest.get("tile_size_m")
    if tile is None:
        return None
    if isinstance(tile, bool) or not isinstance(tile, int | float) or not (math.isfinite(tile) and 0 < tile < 1e9):
        raise InputError(f"tile_size_m must be a positive number of metres or null, got {_short(tile)}", mpath)
    return float(tile)


def _resolution(manifest: dict, mpath: Path) -> tuple[int, int]:
    res = manifest.get("resolution")
    ok = isinstance(res, list) and len(res) == 2
    if not ok or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= MAX_SIDE for v in res):
        raise InputError(f"resolution must be [width, height] in pixels, got {_short(res)}", mpath)
    return res[0], res[1]


def outputs_intact(folder: Path, manifest: dict[str, Any]) -> bool:
    """Every file the manifest lists is inside ``folder`` with the recorded hash (a no-op is safe)."""
    try:
        pack = pack_from_manifest(folder, manifest)
        return all(sha256_file(m.path) == m.sha256 for m in pack.maps.values())
    except (InputError, OSError):
        return False


def verify_sha256(tmap: TextureMap, data: bytes | None = None) -> None:
    """Refuse a map whose bytes (``data``, else the file) no longer match its recorded sha256."""
    if tmap.sha256 is None or tmap.path is None:
        return
    import hashlib

    try:
        got = hashlib.sha256(data).hexdigest() if data is not None else sha256_file(tmap.path)
    except OSError as exc:
        raise InputError(f"cannot read {tmap.role} map: {exc.strerror}", tmap.path) from None
    if got != tmap.sha256:
        raise InputError(
            f"{tmap.role} map changed since it was ingested (sha256 {got[:12]}..., material.json "
            f"records {tmap.sha256[:12]}...); re-run texprep ingest",
            tmap.path,
        )


def pack_from_manifest(folder: Path, manifest: dict[str, Any], *, verify: bool = False) -> MaterialPack:
    """The MaterialPack a manifest describes; ``verify`` also checks every file's sha256."""
    mpath = folder / MANIFEST_NAME
    name = manifest.get("name")
    if not isinstance(name, str) or not name:
        raise InputError(f"name must be a non-empty string, got {_short(name)}", mpath)
    if not isinstance(manifest.get("maps"), dict) or len(manifest["maps"]) > MAX_MAPS:
        raise InputError(f"maps must be an object of at most {MAX_MAPS} roles", mpath)
    maps = {}
    order = {r: i for i, r in enumerate(CORE_ROLES)}  # core roles first, then the rest A-Z
    items = sorted(manifest["maps"].items(), key=lambda kv: (order.get(kv[0], 99), str(kv[0])))
    for role, e in items:
        maps[role] = _map_entry(folder, role, e, mpath)
        if verify:
            verify_sha256(maps[role])
    return MaterialPack(
        name=name, maps=maps, resolution=_resolution(manifest, mpath),
        tile_size_m=_tile_size(manifest, mpath), manifest=manifest, root=folder,
    )

