"""UV-space baking on the GL context: move a textured glTF onto new UVs (every map, normals
re-expressed in the new MikkTSpace frame), merge its materials into one atlas, bake geometry
AO, and measure the result with texprep's renderer (docs/transfer.md).

    from texprep.transfer.job import transfer_file
    summary = transfer_file("DamagedHelmet.glb", "helmet_atlas.glb", TransferOptions(method="atlas"))
"""

from texprep.transfer.options import TransferOptions

__all__ = ["TransferOptions"]
