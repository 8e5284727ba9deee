"""Stages and pipelines: a stage factory checks its options up front and returns a named callable.

A pipeline is a plain list of stages; ``run`` threads an Asset through it. A stage never mutates
its input Asset, it returns a new one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from texprep.types import Asset


@dataclass(frozen=True)
class Stage:
    """A named, option-checked step ``Asset -> Asset``."""

    name: str
    options: Mapping[str, Any]
    fn: Callable[[Asset], Asset]

    def __call__(self, asset: Asset) -> Asset:
        out = self.fn(asset)
        if not isinstance(out, Asset):
            raise TypeError(f"stage {self.name} returned {type(out).__name__}, not Asset")
        return out

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items())
        return f"{self.name}({opts})"


def run(stages: Iterable[Stage], asset: Asset, on_stage: Callable[[Stage], None] | None = None) -> Asset:
    """Apply each stage in order; ``on_stage`` is told before each one (progress display)."""
    for stage in stages:
        if on_stage is not None:
            on_stage(stage)
        asset = stage(asset)
    return asset
