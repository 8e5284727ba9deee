"""Stage ``load``: a model file (any format load_mesh reads) or an embedded sample model."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.registry import register
from texprep.stages.checks import as_path, exactly_one
from texprep.types import Asset, Source


def sample_models() -> tuple[str, ...]:
    from texprep.samples.models import MODELS

    return tuple(MODELS)


@dataclass(frozen=True)
class LoadOptions:
    """``path``: a model file; ``sample``: one of texprep's procedural models (bust, torus, ...)."""

    path: Path | None = None
    sample: str | None = None

    def __post_init__(self) -> None:
        as_path(self, "path")
        exactly_one(path=self.path, sample=self.sample)
        if self.sample is not None and self.sample not in sample_models():
            raise InputError(f"sample must be one of {', '.join(sample_models())}, got {self.sample!r}")


@register("load", LoadOptions)
def load(asset: Asset | None, options: LoadOptions, ctx: RunContext) -> Asset:
    """Read a model (or build a sample) into a new Asset; a material already attached stays."""
    if options.sample is not None:
        from texprep.samples.models import MODELS

        mesh = MODELS[options.sample]()
        model, label = options.sample, options.sample
    else:
        from texprep.geometry.io import load_mesh

        mesh = load_mesh(options.path)
        model, label = str(options.path), options.path.name
    if asset is None:
        return Asset(mesh=mesh, source=Source(model, label))
    return asset.replace(mesh=mesh, uv_layout=None, source=Source(model, label))
