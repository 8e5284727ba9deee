"""Stage ``export.glb``: write the asset as a validator-clean .glb at the cell's output path."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from texprep.context import RunContext, template_fields
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import need_mesh
from texprep.types import Asset


@dataclass(frozen=True)
class ExportOptions:
    """``name``: a file-name template such as "{model}_{method}.glb" (None: the run's template).

    ``quantize``: KHR_mesh_quantization (docs/gltf.md); the errors it adds go to Asset.outputs.quantization.
    """

    name: str | None = None
    quantize: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.quantize, bool):
            raise InputError(f"quantize must be true or false, got {self.quantize!r}")
        if self.name is not None:
            template_fields(self.name)
            if not self.name.lower().endswith(".glb"):
                raise InputError(f"name must end in .glb, got {self.name!r}")


def _outputs(options: ExportOptions, ctx: RunContext) -> tuple[Path, ...]:
    path = ctx.output_path(options.name)
    if path.suffix.lower() != ".glb":
        raise InputError(f"output name template {options.name or ctx.name_template!r} must end in .glb")
    return (path,)


@register("export.glb", ExportOptions, outputs=_outputs)
def export_glb(asset: Asset | None, options: ExportOptions, ctx: RunContext) -> Asset:
    """Gather + encode the asset and write it atomically (texprep.gltf.write_glb)."""
    from texprep.gltf import gather, write_model

    need_mesh(asset, "export.glb")
    (path,) = _outputs(options, ctx)
    model = gather(asset, options.quantize)
    write_model(model, path, command="export.glb")  # the stamp names the stage, whichever road ran it
    quantization = model.stats.get("quantization") if options.quantize else asset.outputs.quantization
    return asset.replace(outputs=asset.outputs.wrote(path, glb=True, quantization=quantization))
