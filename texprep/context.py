"""Run settings handed to every stage: where outputs go, isolation, timeouts, cache, progress.

A stage's own options say *what* it computes (a method and its parameters); the context says
*how this run* executes it. Keeping them apart lets one stage list run from the CLI, a recipe,
a process pool or a Dask worker with the same results.
"""

from __future__ import annotations

import logging
import os
import string
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from texprep.errors import InputError

DEFAULT_TEMPLATE = "{model}_{method}.glb"
CACHE_NAME = ".texprep-cache"  # the default cache folder inside the output folder


def template_fields(template: str) -> tuple[str, ...]:
    """The ``{name}`` fields a file-name template uses (InputError naming the template if bad)."""
    try:
        names = [f for _, f, _, _ in string.Formatter().parse(template) if f is not None]
    except ValueError as exc:
        raise InputError(f"output name template {template!r} is malformed: {exc}") from None
    for name in names:
        if not name.isidentifier():
            raise InputError(f"output name template {template!r}: field {{{name}}} must be a plain name")
    return tuple(dict.fromkeys(names))


def name_max(folder: Path) -> int:
    """The longest file name (bytes) the file system of ``folder`` (or its nearest parent) takes."""
    for base in (folder, *folder.parents):
        try:
            return os.pathconf(base, "PC_NAME_MAX")
        except FileNotFoundError:
            continue
        except (OSError, ValueError):
            break
    return 255  # POSIX NAME_MAX on every common file system


@dataclass(frozen=True)
class RunContext:
    """How a stage list runs; ``progress`` and ``logger`` stay in this process (not shipped)."""

    out_dir: Path | None = None
    name_template: str = DEFAULT_TEMPLATE
    isolate: bool = True
    timeout: float | None = None  # a native child's limit; None: isolate.child_timeout() (one default)
    cache_dir: Path | None = None
    overwrite: bool = False
    label: str | None = None  # names the job in errors, e.g. the model's file name
    values: Mapping[str, str] = field(default_factory=dict)  # this cell's matrix values
    progress: Callable[[str], None] | None = field(default=None, compare=False, repr=False)
    logger: logging.Logger | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.timeout is not None and not self.timeout > 0:
            raise InputError(f"timeout must be a positive number of seconds, got {self.timeout}")
        template_fields(self.name_template)
        object.__setattr__(self, "values", MappingProxyType(dict(self.values)))
        for name in ("out_dir", "cache_dir"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Path):
                object.__setattr__(self, name, Path(value))

    def say(self, message: str) -> None:
        if self.progress is not None:
            self.progress(message)
        if self.logger is not None:
            self.logger.info(message)

    def cache_root(self) -> Path:
        """Where stages share work between cells (ingested packs): ``cache_dir`` or out/.cache."""
        return self.cache_dir or (self.out_dir or Path(".")) / CACHE_NAME

    def with_values(self, **values: Any) -> RunContext:
        return replace(self, values={**self.values, **{k: str(v) for k, v in values.items()}})

    def output_path(self, template: str | None = None, **values: Any) -> Path:
        """The output file for this cell: ``out_dir / template.format(values)``."""
        tpl = template or self.name_template
        merged = {**self.values, **{k: str(v) for k, v in values.items()}}
        missing = [f for f in template_fields(tpl) if f not in merged]
        if missing:
            raise InputError(
                f"output name template {tpl!r} uses {{{missing[0]}}}, which this run does not "
                f"define (it has: {', '.join(sorted(merged)) or 'nothing'})"
            )
        try:
            name = tpl.format(**merged)
        except (ValueError, TypeError) as exc:  # a bad format spec, e.g. {model:d}
            raise InputError(f"output name template {tpl!r}: {exc}") from None
        if not name or Path(name).is_absolute() or ".." in Path(name).parts:
            raise InputError(f"output name {name!r} (from template {tpl!r}) must stay inside the output folder")
        out = self.out_dir or Path(".")
        limit = name_max(out)
        for part in Path(name).parts:
            if len(os.fsencode(part)) > limit:
                raise InputError(f"output name template {tpl!r} gives a file name of {len(os.fsencode(part))} "
                                 f"bytes; the file system allows {limit}")
        return out / name

    def __reduce__(self):  # a mappingproxy does not pickle: rebuild from plain field values
        values = (getattr(self, f.name) for f in fields(self))
        return (type(self), tuple(dict(v) if isinstance(v, MappingProxyType) else v for v in values))

    def shippable(self) -> RunContext:
        """A copy that pickles: the progress callback and logger stay behind."""
        return replace(self, progress=None, logger=None)
