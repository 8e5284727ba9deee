"""material.json: build it from a written plan, and turn it back into a MaterialPack."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from texprep.errors import InputError
from texprep.ingest.hashing import FORMAT, sha256_file
from texprep.types import MaterialPack, TextureMap

MANIFEST_NAME = "material.json"
CORE_ROLES = ("albedo", "normal", "arm", "displacement")
GLTF_DEFAULTS = {"albedo": [1.0, 1.0, 1.0, 1.0], "normal": [0.5, 0.5, 1.0], "ao": 1.0,
                 "roughness": 1.0, "metalness": 0.0}  # glTF's own defaults for absent maps


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of an ingested folder, or None when there is none (a raw pack)."""
    path = folder / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"unreadable manifest: {exc}", path) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(data.get("maps"), dict):
        raise InputError(f"not a {FORMAT} manifest", path)
    return data


def outputs_intact(folder: Path, manifest: dict[str, Any]) -> bool:
    """Every file the manifest lists is there with the recorded hash (so a no-op is safe)."""
    for entry in manifest["maps"].values():
        path = folder / entry["file"]
        if not path.is_file() or sha256_file(path) != entry["sha256"]:
            return False
    return True


def pack_from_manifest(folder: Path, manifest: dict[str, Any]) -> MaterialPack:
    maps = {}
    order = {r: i for i, r in enumerate(CORE_ROLES)}  # core roles first, then the rest A-Z
    for role, e in sorted(manifest["maps"].items(), key=lambda kv: (order.get(kv[0], 99), kv[0])):
        maps[role] = TextureMap(
            role=role, path=folder / e["file"], width=e["width"], height=e["height"],
            channels=e["channels"], bit_depth=e["bit_depth"], colorspace=e["colorspace"],
            source="+".join(s["file"] for s in e["sources"]), sha256=e["sha256"],
            normal_convention=e.get("normal_convention"),
        )
    return MaterialPack(
        name=manifest["name"], maps=maps, resolution=tuple(manifest["resolution"]),
        tile_size_m=manifest.get("tile_size_m"), manifest=manifest, root=folder,
    )
