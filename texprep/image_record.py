"""Proof that texprep wrote a PNG or WebP (a render's frames): one metadata chunk holding
``{"schema", "command", "version", "sha256"}``, where sha256 is the hash of the file's bytes
without that chunk. Any edited byte breaks it; a file that merely copies the chunk into other
pixels does not verify. The PNG chunk is ``tEXt`` with keyword ``texprep``; the WebP one is a
RIFF chunk ``TXPR`` (readers skip unknown chunks). docs/safety.md, "What may be replaced".
"""

from __future__ import annotations

import hashlib
import json
import struct
import zlib
from pathlib import Path
from typing import Any

SCHEMA = "texprep.image/1"
PNG_SIG = b"\x89PNG\r\n\x1a\n"
PNG_KEY = b"texprep\0"
RIFF_ID = b"TXPR"
MAX_BYTES = 1 << 31  # a frame texprep wrote is far smaller; larger files are not read to prove it


def _record(command: str, digest: str) -> bytes:
    from texprep import __version__

    return json.dumps({"schema": SCHEMA, "command": command, "version": __version__, "sha256": digest},
                      sort_keys=True).encode()


def stamp(data: bytes, command: str) -> bytes:
    """``data`` (an encoded PNG or WebP) with texprep's record chunk added."""
    digest = hashlib.sha256(data).hexdigest()
    body = _record(command, digest)
    if data[:8] == PNG_SIG:
        chunk = struct.pack(">I", len(PNG_KEY) + len(body)) + b"tEXt" + PNG_KEY + body
        chunk += struct.pack(">I", zlib.crc32(b"tEXt" + PNG_KEY + body))
        end = 8 + 8 + struct.unpack(">I", data[8:12])[0] + 4  # after IHDR
        return data[:end] + chunk + data[end:]
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        chunk = RIFF_ID + struct.pack("<I", len(body)) + body + b"\0" * (len(body) % 2)
        out = data + chunk
        return out[:4] + struct.pack("<I", len(out) - 8) + out[8:]
    raise ValueError("stamp takes PNG or WebP bytes")


def _split(data: bytes) -> tuple[bytes, dict[str, Any]] | None:
    """(the bytes without the record chunk, the record) of a stamped file, else None."""
    if data[:8] == PNG_SIG:
        pos = 8
        while pos + 12 <= len(data):
            length = struct.unpack(">I", data[pos:pos + 4])[0]
            kind, end = data[pos + 4:pos + 8], pos + 12 + length
            if kind == b"tEXt" and data[pos + 8:pos + 8 + len(PNG_KEY)] == PNG_KEY:
                return data[:pos] + data[end:], _json(data[pos + 8 + len(PNG_KEY):pos + 8 + length])
            if kind == b"IEND":
                return None
            pos = end
        return None
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        pos = 12
        while pos + 8 <= len(data):
            kind, length = data[pos:pos + 4], struct.unpack("<I", data[pos + 4:pos + 8])[0]
            end = pos + 8 + length + length % 2
            if kind == RIFF_ID:
                rest = data[:pos] + data[end:]
                return rest[:4] + struct.pack("<I", len(rest) - 8) + rest[8:], _json(data[pos + 8:pos + 8 + length])
            pos = end
    return None


def _json(raw: bytes) -> dict[str, Any]:
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def image_record(path: str | Path) -> tuple[dict[str, Any], bool] | None:
    """``(record, unedited)`` of a PNG/WebP texprep wrote, else None (as ``ownership.glb_record``)."""
    try:
        path = Path(path)
        if not path.is_file() or path.stat().st_size > MAX_BYTES:
            return None
        data = path.read_bytes()
    except OSError:
        return None
    found = _split(data)
    if found is None or found[1].get("schema") != SCHEMA:
        return None
    rest, rec = found
    return rec, hashlib.sha256(rest).hexdigest() == rec.get("sha256")
