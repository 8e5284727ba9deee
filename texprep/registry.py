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
from texprep.plain import plain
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


def stage_inputs(stages: Iterable[Stage]) -> tuple[Path, ...]:
    """The files and folders a stage list reads: every path-valued option (model, pack, env)."""
    found: list[Path] = []
    for stage in stages:
        opts = stage.options
        if not dataclasses.is_dataclass(opts):
            continue
        for f in dataclasses.fields(opts):
            value = getattr(opts, f.name)
            if isinstance(value, Path):
                found.append(value)
    return tuple(dict.fromkeys(found))


def check_outputs(
    stages: Iterable[Stage], ctx: RunContext, *, owned: Mapping[str, str] | None = None,
    inputs: Iterable[Path] = (),
) -> tuple[Path, ...]:
    """Every file the stage list will write, checked before the first stage runs
    (texprep.ownership.check_outputs: no input, no symlink, nothing of a user's unless
    ``ctx.overwrite``); returns them."""
    from texprep.ownership import check_outputs as check

    stages = tuple(stages)
    outputs = tuple(p for stage in stages for p in stage.outputs(ctx))
    if outputs:
        check(outputs, inputs=(*stage_inputs(stages), *inputs), overwrite=ctx.overwrite, owned=owned,
              root=ctx.out_dir)
    return outputs


Tap = Callable[[Asset, Mapping[int, Any]], Any]  # (the asset one stage left, earlier taps' futures) -> value


def run(
    stages: Iterable[Stage],
    asset: Asset | None = None,
    ctx: RunContext | None = None,
    on_stage: Callable[[Stage], None] | None = None,
    *,
    owned: Mapping[str, str] | None = None,
    taps: Mapping[int, Tap] | None = None,
    tapped: dict[int, Any] | None = None,
    tap_threads: int = 1,
) -> Asset:
    """Apply each stage in order; the one runner every command, recipe and executor uses.

    Before the first stage every declared output is checked (``check_outputs``; ``owned``:
    the files a run record proves texprep wrote). ``taps[i](asset, earlier)`` measures the
    asset stage ``i`` left, beside the stages after it (a thread: numpy releases the GIL);
    ``earlier`` maps the taps started before it to their futures (``.result()`` waits). Each
    result goes into ``tapped[i]`` once the last stage is done (a tap's error is raised then).
    ``tap_threads``: how many taps may run at once (1: one after another, in stage order).
    """
    ctx = ctx or RunContext()
    stages = tuple(stages)
    check_outputs(stages, ctx, owned=owned)
    pending: dict[int, Any] = {}
    pool = None
    try:
        for i, stage in enumerate(stages):
            if on_stage is not None:
                on_stage(stage)
            ctx.say(stage.name)
            asset = stage(asset, ctx)
            if taps and i in taps:
                earlier = dict(pending)
                if i == len(stages) - 1:
                    pending[i] = _Done(taps[i], asset, earlier)
                else:
                    if pool is None:
                        from concurrent.futures import ThreadPoolExecutor

                        pool = ThreadPoolExecutor(max_workers=tap_threads, thread_name_prefix="texprep-tap")
                    pending[i] = pool.submit(taps[i], asset, earlier)
        if asset is None:
            raise InputError("the stage list is empty: nothing to run")
        for i, fut in pending.items():
            value = fut.result()
            if tapped is not None:
                tapped[i] = value
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return asset


class _Done:
    """A tap on the last stage runs in this thread: there is nothing left to overlap with."""

    def __init__(self, fn: Tap, asset: Asset, earlier: Mapping[int, Any]) -> None:
        self._value = fn(asset, earlier)

    def result(self) -> Any:
        return self._value


# --- batch-level steps: run once after every cell of a batch (contact sheets, the report) ------


@dataclass(frozen=True)
class BatchStepDef:
    """A registered batch-level step: ``fn(plan, records, ctx, options) -> {name: path}``."""

    name: str
    options: type
    fn: Callable[..., Mapping[str, str]]
    outputs: Callable[[Any, Any], tuple[Path, ...]]  # (plan, options) -> the folders it replaces whole
    command: str = ""  # the name its folders' ownership records carry (texprep.ownership)


@dataclass(frozen=True)
class BatchStep:
    """A named batch-level step with its options; pickles by name as a Stage does."""

    name: str
    options: Any

    def outputs(self, plan: Any) -> tuple[Path, ...]:
        return tuple(get_batch(self.name).outputs(plan, self.options))

    def __call__(self, plan: Any, records: Any, ctx: RunContext) -> Mapping[str, str]:
        return get_batch(self.name).fn(plan, records, ctx, self.options)


_BATCH: dict[str, BatchStepDef] = {}
_ASKS: dict[str, Callable[[Any], tuple[BatchStep, ...]]] = {}  # stage name -> the batch steps it asks for


def register_batch(
    name: str, options: type, *, outputs: Callable[[Any, Any], tuple[Path, ...]], command: str | None = None,
) -> Callable:
    """Decorator: register ``fn(plan, records, ctx, options)`` as batch-level step ``name``;
    ``outputs(plan, options)`` names the folders it replaces whole (checked before any cell)."""

    def deco(fn: Callable[..., Mapping[str, str]]) -> Callable[..., Mapping[str, str]]:
        if name in _BATCH and _BATCH[name].fn is not fn:
            raise ValueError(f"batch step {name!r} is registered twice")
        _BATCH[name] = BatchStepDef(name, options, fn, outputs, command or name)
        return fn

    return deco


def asks_for(stage_name: str, fn: Callable[[Any], tuple[BatchStep, ...]]) -> None:
    """Declare that stage ``stage_name`` with some options asks for batch steps ``fn(options)``."""
    _ASKS[stage_name] = fn


def get_batch(name: str) -> BatchStepDef:
    _ensure_loaded()
    try:
        return _BATCH[name]
    except KeyError:
        hint = _suggest(name, _BATCH) or f" (known: {', '.join(sorted(_BATCH)) or 'none'})"
        raise InputError(f"unknown batch step {name!r}{hint}") from None


def make_batch(name: str, **values: Any) -> BatchStep:
    sdef = get_batch(name)
    return BatchStep(name, build_options(StageDef(name, sdef.options, lambda a, o, c: a, ""), values))


def batch_steps(plan: Any) -> tuple[BatchStep, ...]:
    """The plan's batch-level steps: those it declares, then those its cells' stages ask for."""
    _ensure_loaded()
    steps = list(getattr(plan, "after", ()) or ())
    for cell in plan.cells:
        for stage in cell.stages:
            ask = _ASKS.get(stage.name)
            if ask is not None:
                steps.extend(ask(stage.options))
    return tuple(dict.fromkeys(steps))
