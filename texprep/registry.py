"""The stage registry: every stage by name, with a typed options dataclass and its defaults.

A stage is ``(name, options)``: the function is looked up by name when the stage runs, so a
stage pickles as two small values and travels to a process pool or a Dask worker. Options are
a frozen dataclass whose ``__post_init__`` checks them, so ``make`` fails before any I/O.

    register("uv.box", BoxOptions)(box_stage)      # box_stage(asset, options, ctx) -> Asset
    stage = make("uv.box", tile_size=0.5)          # checked now
    asset = run([make("load", path="bust.obj"), stage], ctx=RunContext())
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from texprep.context import RunContext
from texprep.errors import InputError
from texprep.types import Asset

StageFn = Callable[[Any, Any, RunContext], Asset]  # (asset or None, options, ctx) -> Asset
OutputsFn = Callable[[Any, RunContext], tuple[Path, ...]]  # (options, ctx) -> files it writes
STAGE_MODULES = ("texprep.stages",)  # imported on first lookup: registering is a side effect


@dataclass(frozen=True)
class StageDef:
    """One registered stage: its name, options type, function and one-line summary."""

    name: str
    options: type
    fn: StageFn
    summary: str
    outputs: OutputsFn | None = None  # the files a run will write, known before it runs

    def defaults(self) -> dict[str, Any]:
        out = {}
        for f in dataclasses.fields(self.options):
            if f.default is not dataclasses.MISSING:
                out[f.name] = f.default
            elif f.default_factory is not dataclasses.MISSING:
                out[f.name] = f.default_factory()
        return out

    def required(self) -> tuple[str, ...]:
        return tuple(
            f.name for f in dataclasses.fields(self.options)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        )


_REGISTRY: dict[str, StageDef] = {}
_loaded = False


def register(name: str, options: type, *, outputs: OutputsFn | None = None) -> Callable[[StageFn], StageFn]:
    """Decorator: register a module-level ``fn(asset, options, ctx) -> Asset`` under ``name``.

    ``outputs(options, ctx)`` names the files the stage writes (for plans, resume and clashes).
    """
    if not dataclasses.is_dataclass(options):
        raise TypeError(f"stage {name}: options must be a dataclass, got {options!r}")

    def deco(fn: StageFn) -> StageFn:
        if name in _REGISTRY and _REGISTRY[name].fn is not fn:
            raise ValueError(f"stage {name!r} is registered twice")
        summary = (fn.__doc__ or "").strip().splitlines()[0] if fn.__doc__ else ""
        _REGISTRY[name] = StageDef(name, options, fn, summary, outputs)
        return fn

    return deco


def _ensure_loaded() -> None:
    global _loaded
    if not _loaded:
        for module in STAGE_MODULES:
            importlib.import_module(module)
        _loaded = True


def names() -> tuple[str, ...]:
    _ensure_loaded()
    return tuple(sorted(_REGISTRY))


def get(name: str) -> StageDef:
    """The StageDef registered as ``name``; InputError with a close match if there is none."""
    _ensure_loaded()
    try:
        return _REGISTRY[name]
    except KeyError:
        hint = _suggest(name, _REGISTRY) or f" (known: {', '.join(sorted(_REGISTRY))})"
        raise InputError(f"unknown stage {name!r}{hint}") from None


def _suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


@dataclass(frozen=True)
class Stage:
    """A named, option-checked step; pickles by name (the function is looked up when run)."""

    name: str
    options: Any

    def __call__(self, asset: Asset | None, ctx: RunContext | None = None) -> Asset:
        out = get(self.name).fn(asset, self.options, ctx or RunContext())
        if not isinstance(out, Asset):
            raise TypeError(f"stage {self.name} returned {type(out).__name__}, not Asset")
        return out

    def outputs(self, ctx: RunContext) -> tuple[Path, ...]:
        """The files this stage writes when run with ``ctx`` (empty for in-memory stages)."""
        fn = get(self.name).outputs
        return () if fn is None else tuple(fn(self.options, ctx))

    def as_dict(self) -> dict[str, Any]:
        """The options as plain data (what run.json and --dry-run show)."""
        return plain(self.options)

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items())
        return f"{self.name}({opts})"


def plain(value: Any) -> Any:
    """Options (or any value) as JSON-ready data: dataclasses to dicts, tuples to lists, paths to str."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "__fspath__"):
        return str(value)
    return value


def make(name: str, options: Any = None, /, **kwargs: Any) -> Stage:
    """Build stage ``name`` from an options instance or keywords; options are checked now."""
    sdef = get(name)
    if options is not None:
        if kwargs:
            raise TypeError("give an options object or keywords, not both")
        if not isinstance(options, sdef.options):
            raise TypeError(f"stage {name}: options must be {sdef.options.__name__}")
        return Stage(name, options)
    return Stage(name, build_options(sdef, kwargs))


def build_options(sdef: StageDef, values: Mapping[str, Any], where: str = "") -> Any:
    """``sdef.options(**values)`` with unknown names, missing values and wrong types named.

    ``where`` replaces the default "stage NAME" prefix of messages (a recipe passes
    "file.toml: stage 3 (uv.box)").
    """
    prefix = where or f"stage {sdef.name}"
    fields = {f.name: f for f in dataclasses.fields(sdef.options)}
    for key in values:
        if key not in fields:
            raise InputError(f"{prefix}: unknown option {key!r}{_suggest(key, fields)}")
    for key in sdef.required():
        if key not in values:
            raise InputError(f"{prefix}: option {key!r} is required")
    hints = typing.get_type_hints(sdef.options)
    coerced = {}
    for key, value in values.items():
        try:
            coerced[key] = coerce(value, hints.get(key, Any))
        except (TypeError, ValueError) as exc:
            raise InputError(f"{prefix}: option {key!r}: {exc}") from None
        except InputError as exc:  # a nested options table (e.g. [stage.xatlas]) named its own key
            raise InputError(f"{prefix}: option {key!r}: {exc.message}", exc.path) from None
    try:
        return sdef.options(**coerced)
    except InputError as exc:
        raise InputError(f"{prefix}: {exc.message}", exc.path) from None


def coerce(value: Any, hint: Any) -> Any:
    """Check ``value`` against a type hint; ints widen to float, lists become tuples."""
    if hint is Any:
        return value
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(value, arg)
            except (TypeError, ValueError) as exc:
                errors.append(str(exc))
        raise TypeError(errors[0] if len(errors) == 1 else f"expected {_hint_name(hint)}, got {value!r}")
    if origin is typing.Literal:
        args = typing.get_args(hint)
        # True == 1: a bool matches only a bool of the literal, never its 1
        if value in args and (not isinstance(value, bool) or any(a is value for a in args)):
            return value
        raise ValueError(f"must be one of {', '.join(map(repr, typing.get_args(hint)))}, got {value!r}")
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise TypeError(f"expected a list, got {value!r}")
        args = typing.get_args(hint)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ValueError(f"expected {len(args)} values, got {len(value)}")
            return tuple(coerce(v, a) for v, a in zip(value, args, strict=True))
        inner = args[0] if args else Any
        return tuple(coerce(v, inner) for v in value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TypeError(f"expected a number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f"expected an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise TypeError(f"expected true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise TypeError(f"expected a string, got {value!r}")
        return value
    if hint is Path:
        if not isinstance(value, (str, Path)):
            raise TypeError(f"expected a path, got {value!r}")
        return Path(value)
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        if isinstance(value, hint):
            return value
        if not isinstance(value, Mapping):
            raise TypeError(f"expected a table of {hint.__name__} options, got {value!r}")
        nested = StageDef(hint.__name__, hint, lambda a, o, c: a, "")
        return build_options(nested, value, where=hint.__name__)
    return value


def _hint_name(hint: Any) -> str:
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")


def run(
    stages: Iterable[Stage],
    asset: Asset | None = None,
    ctx: RunContext | None = None,
    on_stage: Callable[[Stage], None] | None = None,
) -> Asset:
    """Apply each stage in order; the one runner every command, recipe and executor uses."""
    ctx = ctx or RunContext()
    for stage in stages:
        if on_stage is not None:
            on_stage(stage)
        ctx.say(stage.name)
        asset = stage(asset, ctx)
    if asset is None:
        raise InputError("the stage list is empty: nothing to run")
    return asset
