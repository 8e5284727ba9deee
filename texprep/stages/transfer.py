"""Stage ``bake.transfer``: the asset's glTF moved onto new UVs, every map baked onto one atlas
(texprep.transfer, docs/transfer.md), written as a .glb at the cell's output path.

It reads the model file the ``load`` stage named (per-texture UV sets, transforms and samplers
are not in the Asset) and writes through texprep's glb path: the output is checked before the
work (never an input, never a file texprep did not write unless the run overwrites) and written
atomically. The asset it returns is the written file, so a ``render`` stage after it draws that.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import need_mesh
from texprep.transfer.options import TransferOptions
from texprep.types import Asset


def _outputs(options: TransferOptions, ctx: RunContext) -> tuple[Path, ...]:
    path = ctx.output_path(options.name)
    if path.suffix.lower() != ".glb":
        raise InputError(f"output name template {options.name or ctx.name_template!r} must end in .glb")
    return (path,)


@register("bake.transfer", TransferOptions, outputs=_outputs)
def transfer(asset: Asset | None, options: TransferOptions, ctx: RunContext) -> Asset:
    """Bake a glTF's maps onto new UVs (one atlas, one material per compatible group), write a .glb."""
    from texprep.geometry.io import load_mesh
    from texprep.transfer.job import transfer_file

    need_mesh(asset, "bake.transfer")
    model = asset.source.model
    if model is None or Path(model).suffix.lower() not in (".gltf", ".glb") or not Path(model).is_file():
        raise InputError("bake.transfer needs a glTF model file loaded by the load stage", model)
    (path,) = _outputs(options, ctx)
    summary = transfer_file(model, path, options, ctx, overwrite=ctx.overwrite)
    # the written model is the asset now: its mesh, no material or layout of the loaded one
    return asset.replace(mesh=load_mesh(path), material=None, uv_layout=None,
                         source=replace(asset.source, model=str(path)),
                         outputs=asset.outputs.wrote(path, glb=True, transfer=summary))
