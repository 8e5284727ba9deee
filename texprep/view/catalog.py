"""What ``texprep view`` offers: models, packs, environments and methods, each by its stem.

A stem is what the page's URL names (``?model=suzanne&pack=metal_plate&env=royal_esplanade_1k``);
with no arguments the catalog is the demo's procedural models, its sample pack and the
generated sky (nothing downloaded).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from texprep.errors import InputError
from texprep.geometry.unwrap import AS_IS, PROJECTIONS

SAMPLE_MODELS = ("bust", "capsule", "torus")  # texprep.demo.DEMO_MODELS
SAMPLE_PACK = "tiles"  # material.ingest's procedural pack
SAMPLE_TILE_M = 0.25  # as the demo: one tile per 25 cm on the ~1 m sample models
SKY = "sky"  # the generated sky, `texprep render`'s default environment
ALL_METHODS = (AS_IS, *PROJECTIONS)
MODES = ("pbr", "checker", "stretch", "angle", "area", "density", "seams", "normals")
GLTF = (".gltf", ".glb")


@dataclass(frozen=True)
class Model:
    stem: str
    path: Path | None = None  # None: a procedural sample
    sample: str | None = None

    @property
    def gltf(self) -> bool:
        return self.path is not None and self.path.suffix.lower() in GLTF


@dataclass(frozen=True)
class Pack:
    stem: str
    path: Path | None = None  # None: the procedural sample pack


@dataclass(frozen=True)
class Env:
    stem: str
    path: Path | None = None  # None: the generated sky


@dataclass(frozen=True)
class Catalog:
    models: dict[str, Model] = field(default_factory=dict)
    packs: dict[str, Pack] = field(default_factory=dict)
    envs: dict[str, Env] = field(default_factory=dict)
    methods: tuple[str, ...] = ALL_METHODS

    def default_method(self, model: Model) -> str:
        """A glTF opens with its own UVs and material (as `texprep render` draws it)."""
        if model.gltf and AS_IS in self.methods:
            return AS_IS
        return next((m for m in self.methods if m != AS_IS), self.methods[0])

    def default_pack(self, model: Model) -> str:
        """"" (the model's own material) for a glTF, else the first pack."""
        return "" if model.gltf or not self.packs else next(iter(self.packs))

    def to_json(self) -> dict:
        return {
            "models": [{"stem": m.stem, "kind": "sample" if m.path is None else m.path.suffix.lower()[1:],
                        "default_method": self.default_method(m), "default_pack": self.default_pack(m)}
                       for m in self.models.values()],
            "packs": [p.stem for p in self.packs.values()],
            "envs": [e.stem for e in self.envs.values()],
            "methods": list(self.methods),
            "modes": list(MODES),
        }


def _stem(path: Path, taken: dict) -> str:
    base = path.stem if path.is_file() else path.name
    stem, i = base, 2
    while stem in taken:  # two files of one name: the second becomes name-2
        stem, i = f"{base}-{i}", i + 1
    return stem


def build(models: list[Path] | None = None, packs: list[Path] | None = None, envs: list[Path] | None = None,
          methods: list[str] | None = None) -> Catalog:
    """The catalog of the command line's arguments (a missing path is one InputError line)."""
    for path in [*(models or []), *(packs or []), *(envs or [])]:
        if not os.path.exists(path):
            raise InputError("no such file or folder", path)
    for m in methods or []:
        if m not in ALL_METHODS:
            raise InputError(f"unknown method {m!r}; choose from {', '.join(ALL_METHODS)}")
    cat = Catalog(methods=tuple(dict.fromkeys(methods)) if methods else ALL_METHODS)
    if models:
        for p in models:
            p = Path(p).absolute()
            cat.models[_stem(p, cat.models)] = Model(_stem(p, cat.models), p)
    else:
        for name in SAMPLE_MODELS:
            cat.models[name] = Model(name, sample=name)
    if packs:
        for p in packs:
            p = Path(p).absolute()
            cat.packs[_stem(p, cat.packs)] = Pack(_stem(p, cat.packs), p)
    elif not models or not all(m.gltf for m in cat.models.values()):
        cat.packs[SAMPLE_PACK] = Pack(SAMPLE_PACK)
    for p in envs or []:  # the user's maps first: the page opens on the first
        p = Path(p).absolute()
        cat.envs[_stem(p, cat.envs)] = Env(_stem(p, cat.envs), p)
    cat.envs.setdefault(SKY, Env(SKY))
    return cat
