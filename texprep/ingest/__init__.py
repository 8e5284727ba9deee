"""Texture-pack ingest: recognise maps by name, pack ARM, fix normals, write a manifest."""

from __future__ import annotations

from texprep.ingest.channels import dx_to_gl, pack_arm, split_arm
from texprep.ingest.imageio import DEFAULT_MAX_PIXELS
from texprep.ingest.loader import load_pack
from texprep.ingest.manifest import MANIFEST_NAME
from texprep.ingest.naming import MAP_TOKENS, parse_name
from texprep.ingest.writer import ingest_pack

__all__ = [
    "DEFAULT_MAX_PIXELS",
    "MANIFEST_NAME",
    "MAP_TOKENS",
    "dx_to_gl",
    "ingest_pack",
    "load_pack",
    "pack_arm",
    "parse_name",
    "split_arm",
]
