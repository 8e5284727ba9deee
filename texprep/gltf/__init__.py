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
    pieces, at = _zero_stamped(model, command)
    digest = _sha256(pieces)
    js = pieces[2]
    pieces[2] = js[:at] + digest.encode() + js[at + len(digest):]
    return pieces


def _zero_stamped(model: GltfModel, command: str) -> tuple[list, int]:
    """The pieces with the stamp's hash zeroed, and where in the JSON piece the hex digest goes."""
    from texprep import __version__
    from texprep.ownership import GLB_HASH_KEY, ZERO_HASH

    doc_asset = dict(model.doc.get("asset", {}))
    extras = dict(doc_asset.get("extras", {}))
    extras["texprep"] = {"command": command, "version": __version__, GLB_HASH_KEY: ZERO_HASH}
    doc_asset["extras"] = extras
    pieces = glb_pieces(GltfModel(doc={**model.doc, "asset": doc_asset}, blobs=model.blobs))
    pieces[2] = bytes(pieces[2])
    prefix = f'"{GLB_HASH_KEY}":"'.encode()
    at = pieces[2].index(prefix + ZERO_HASH.encode()) + len(prefix)  # the first: ours, as before
    return pieces, at


def _sha256(pieces: list) -> str:
    import hashlib

    digest = hashlib.sha256()
    for piece in pieces:
        digest.update(piece)
    return digest.hexdigest()


def write_model(model: GltfModel, path: str | Path, *, command: str = "write_glb") -> Path:
    """Encode a gathered ``model`` (stamped as ``command``'s output) and write it atomically.

    The stamp's sha256 is computed on a thread while the pieces are written (both release the
    GIL), then written over the zeros in place: the bytes ``stamped_pieces`` gives (tested).
    """
    from concurrent.futures import ThreadPoolExecutor

    pieces, at = _zero_stamped(model, command)
    with ThreadPoolExecutor(1, thread_name_prefix="texprep-stamp") as pool:
        digest = pool.submit(_sha256, pieces)
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            fh.writelines(pieces)  # streamed: no joined copy of the whole file in memory
            fh.seek(len(pieces[0]) + len(pieces[1]) + at)
            fh.write(digest.result().encode())
    return Path(path)


def write_glb(asset: Asset, path: str | Path, *, command: str = "write_glb", quantize: bool = False) -> Path:
    """Gather + encode ``asset`` (KHR_mesh_quantization if ``quantize``) and write it atomically."""
    return write_model(gather(asset, quantize), path, command=command)
