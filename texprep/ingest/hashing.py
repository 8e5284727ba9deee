"""Content hashes: per-file sha256 and the fingerprint that makes re-runs a no-op."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

FORMAT = "texprep.material/1"  # bump when outputs change meaning: old manifests then re-run
RULES = 3  # bump when the same inputs give other outputs (2: CMYK JPEGs converted, "assumed";
# 3: an OpenGL 8-bit RGB normal and a 16-bit grey PNG displacement copied as they are)


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fingerprint(sources: dict[str, str], options: dict[str, Any]) -> str:
    """sha256 over the inputs' names+hashes, the options and the output format version."""
    blob = json.dumps({"format": FORMAT, "rules": RULES, "sources": sources, "options": options}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()
