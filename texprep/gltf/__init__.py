"""glTF 2.0 output: gather (Asset -> GltfModel) kept apart from encode (GltfModel -> GLB).

Reading lives in texprep.gltf.read (read_glb is re-exported here).
"""

from __future__ import annotations

from pathlib import Path

from texprep.atomic import atomic_path
from texprep.gltf.encode import encode_glb, glb_pieces
from texprep.gltf.gather import gather
from texprep.gltf.model import GltfModel
from texprep.gltf.read import read_glb
from texprep.types import Asset

__all__ = ["GltfModel", "encode_glb", "gather", "read_glb", "write_glb", "write_model"]


def stamped_pieces(model: GltfModel, command: str = "write_glb") -> list[memoryview | bytes]:
    """The GLB pieces of ``model`` with ``asset.extras.texprep`` = command, version and the sha256
    of the whole file (computed with that hash zeroed), so a later run can tell texprep's own
    unedited output from a user's file (docs/safety.md)."""
    import hashlib

    from texprep import __version__
    from texprep.ownership import GLB_HASH_KEY, ZERO_HASH

    doc_asset = dict(model.doc.get("asset", {}))
    extras = dict(doc_asset.get("extras", {}))
    extras["texprep"] = {"command": command, "version": __version__, GLB_HASH_KEY: ZERO_HASH}
    doc_asset["extras"] = extras
    pieces = glb_pieces(GltfModel(doc={**model.doc, "asset": doc_asset}, blobs=model.blobs))
    digest = hashlib.sha256()
    for piece in pieces:
        digest.update(piece)
    needle = f'"{GLB_HASH_KEY}":"{ZERO_HASH}"'.encode()
    # pieces: header, JSON chunk header, JSON; the hex digest has the zeros' length exactly
    pieces[2] = bytes(pieces[2]).replace(needle, f'"{GLB_HASH_KEY}":"{digest.hexdigest()}"'.encode(), 1)
    return pieces


def write_model(model: GltfModel, path: str | Path, *, command: str = "write_glb") -> Path:
    """Encode a gathered ``model`` (stamped as ``command``'s output) and write it atomically."""
    pieces = stamped_pieces(model, command)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.writelines(pieces)  # streamed: no joined copy of the whole file in memory
    return Path(path)


def write_glb(asset: Asset, path: str | Path, *, command: str = "write_glb", quantize: bool = False) -> Path:
    """Gather + encode ``asset`` (KHR_mesh_quantization if ``quantize``) and write it atomically."""
    return write_model(gather(asset, quantize), path, command=command)
