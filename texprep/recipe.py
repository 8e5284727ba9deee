"""Recipes: a TOML file names inputs, a matrix and a stage list; ``load_recipe`` plans its cells.

Everything is checked when the recipe loads (unknown keys, stages and options with a close
match, wrong types, missing inputs, globs that match nothing, two cells writing one file), so a
bad recipe fails with one line before anything is written. The format is in docs/recipes.md.
"""

from __future__ import annotations

import difflib
import glob
import itertools
import os
import re
import tomllib
import typing
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from texprep import registry
from texprep.batch.cell import Cell, RecipePlan
from texprep.context import DEFAULT_TEMPLATE, RunContext
from texprep.errors import InputError, kind_of
from texprep.plain import plain

TOP_KEYS = ("name", "description", "output", "template", "inputs", "matrix", "settings", "stage", "batch")
INPUT_KINDS = ("model", "sample", "pack")  # files, embedded sample models, texture packs
SETTINGS = ("isolate", "timeout", "cache_dir", "overwrite")
DEFAULT_OUTPUT = "texprep-run"
# the option a stage's input comes from when the stage leaves it unset, and its axis
INPUT_OPTIONS = {"load": ("path", "model"), "material.ingest": ("pack", "pack")}
_ENV = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)(?::-([^}]*))?\}|\$([A-Za-z_][A-Za-z0-9_]*)")
_FIELD = re.compile(r"\{([^{}]*)\}")


def _suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def expand_env(text: str, where: str) -> str:
    """``${VAR}``, ``${VAR:-default}`` and ``$VAR``; an unset variable without default is an error."""

    def sub(m: re.Match[str]) -> str:
        name = m[1] or m[3]
        value = os.environ.get(name)
        if value:
            return value
        if m[2] is not None:
            return m[2]
        raise InputError(f"{where}: environment variable {name} is not set")

    return _ENV.sub(sub, text)


def _resolve(text: str, base: Path, where: str) -> Path:
    p = Path(expand_env(text, where)).expanduser()
    return p if p.is_absolute() else base / p


# --- overrides -----------------------------------------------------------------------------


def parse_value(text: str) -> Any:
    """A ``--set`` value as TOML (``0.5``, ``true``, ``["box"]``, ``"x"``); else the plain string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_override(doc: dict[str, Any], item: str) -> None:
    """Set ``KEY=VALUE`` in the raw recipe; dotted keys, ``stage.N`` is the N-th stage (from 1)."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(f"override {item!r} must look like KEY=VALUE, e.g. matrix.method=[\"box\"]")
    parts = key.split(".")
    if parts[0] not in TOP_KEYS:
        raise InputError(f"override {key!r}: unknown recipe key {parts[0]!r}{_suggest(parts[0], TOP_KEYS)}")
    node: Any = doc
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            stages = len(node)
            if not part.isdigit() or not 1 <= int(part) <= stages:
                raise InputError(f"override {key!r}: stage {part} does not exist (the recipe has {stages} stages, 1 to {stages})")
            node = node[int(part) - 1]
            continue
        if part not in node:
            if part == "stage":
                raise InputError(f"override {key!r}: the recipe has no stages")
            node[part] = {}
        node = node[part]
        if not isinstance(node, (dict, list)):
            raise InputError(f"override {key!r}: {'.'.join(parts[: i + 1])} is a value, not a table")
    if isinstance(node, list):
        raise InputError(f"override {key!r}: name a stage option, e.g. stage.{parts[-1]}.tile_size=0.5")
    node[parts[-1]] = parse_value(text.strip())


# --- inputs and matrix ---------------------------------------------------------------------


def _as_list(value: Any, where: str) -> list[Any]:
    items = value if isinstance(value, list) else [value]
    if not items:
        raise InputError(f"{where} is an empty list")
    return items


def _input_name(path: Path) -> str:
    return path.stem if path.is_file() else path.name


def _glob_inputs(kind: str, patterns: Any, base: Path) -> list[tuple[str, Path]]:
    """(name, path) for every file (model) or folder / .zip (pack) the patterns match."""
    found: dict[Path, None] = {}
    for pattern in _as_list(patterns, f"inputs.{kind}"):
        if not isinstance(pattern, str):
            raise InputError(f"inputs.{kind}: expected a path or glob string, got {pattern!r}")
        full = _resolve(pattern, base, f"inputs.{kind}")
        if glob.has_magic(str(full)):
            hits = [Path(p) for p in sorted(glob.glob(str(full), recursive=True))]
            hits = [p for p in hits if (p.is_file() if kind == "model" else p.is_dir() or p.suffix.lower() == ".zip")]
            if not hits:
                what = "model file" if kind == "model" else "pack folder or .zip"
                raise InputError(f"inputs.{kind}: {pattern!r} matches no {what} ({full})")
        else:
            if not full.exists():
                raise InputError(f"inputs.{kind}: {'model' if kind == 'model' else 'texture pack'} not found: {full}")
            if kind == "model" and not full.is_file():
                if full.is_dir():
                    raise InputError(f"inputs.model: {full} is a folder; give model files or a glob such as '{pattern}/*.obj'")
                raise InputError(f"inputs.model: {full} is {kind_of(full)}, not a model file")
            if kind == "pack" and not (full.is_dir() or full.suffix.lower() == ".zip"):
                raise InputError(f"inputs.pack: {full} is neither a pack folder nor a .zip file")
            hits = [full]
        for p in hits:
            found[p.resolve()] = None
    out = [(_input_name(p), p) for p in found]
    seen: dict[str, Path] = {}
    for name, p in out:
        if name in seen:
            raise InputError(f"inputs.{kind}: {seen[name]} and {p} are both named {name!r}; "
                             "cells are named by it, so list only one")
        seen[name] = p
    return out


def _samples(names: Any) -> list[tuple[str, None]]:
    from texprep.stages.load import sample_models

    out = []
    for name in _as_list(names, "inputs.sample"):
        if name not in sample_models():
            raise InputError(f"inputs.sample: unknown sample model {name!r}{_suggest(str(name), sample_models())} "
                             f"(choose from {', '.join(sample_models())})")
        out.append((name, None))
    return out


def _axes(doc: Mapping[str, Any], base: Path) -> list[tuple[str, list[tuple[str, Any]]]]:
    """The matrix axes in order: model, the [matrix] keys as written, pack; each (name, value)."""
    inputs = doc.get("inputs", {})
    if not isinstance(inputs, dict):
        raise InputError("inputs must be a table")
    for key in inputs:
        if key not in INPUT_KINDS:
            raise InputError(f"inputs: unknown input kind {key!r}{_suggest(key, INPUT_KINDS)} "
                             f"(known: {', '.join(INPUT_KINDS)})")
    if "model" in inputs and "sample" in inputs:
        raise InputError("inputs: give model files or sample models, not both")
    axes: list[tuple[str, list[tuple[str, Any]]]] = []
    if "model" in inputs:
        axes.append(("model", _glob_inputs("model", inputs["model"], base)))
    elif "sample" in inputs:
        axes.append(("model", _samples(inputs["sample"])))
    matrix = doc.get("matrix", {})
    if not isinstance(matrix, dict):
        raise InputError("matrix must be a table of lists, e.g. method = [\"box\", \"spherical\"]")
    for key, values in matrix.items():
        if not key.isidentifier():
            raise InputError(f"matrix: key {key!r} must be a plain name (it is used as {{{key}}})")
        if key in ("model", "pack"):
            raise InputError(f"matrix: {key!r} comes from [inputs]; list the {key}s there")
        items = _as_list(values, f"matrix.{key}")
        for v in items:
            if not isinstance(v, (str, int, float, bool)):
                raise InputError(f"matrix.{key}: values must be strings or numbers, got {v!r}")
        if len({str(v) for v in items}) != len(items):
            raise InputError(f"matrix.{key}: a value is listed twice")
        axes.append((key, [(str(v), v) for v in items]))
    if "pack" in inputs:
        axes.append(("pack", _glob_inputs("pack", inputs["pack"], base)))
    return axes


# --- stages --------------------------------------------------------------------------------


class _Fill:
    """Substitutes ``{key}`` in strings with the cell's matrix values (``{{`` is a brace)."""

    def __init__(self, typed: Mapping[str, Any]) -> None:
        self.typed = typed
        self.used = False

    def __call__(self, value: Any, where: str) -> Any:
        if isinstance(value, list):
            return [self(v, where) for v in value]
        if isinstance(value, dict):
            return {k: self(v, f"{where}.{k}") for k, v in value.items()}
        if not isinstance(value, str) or "{" not in value:
            return value
        whole = _FIELD.fullmatch(value)
        if whole and whole[1] in self.typed:  # "{tile}" alone keeps the matrix value's type
            self.used = True
            return self.typed[whole[1]]

        def sub(m: re.Match[str]) -> str:
            key = m[1]
            if key not in self.typed:
                have = ", ".join(self.typed) or "none"
                raise InputError(f"{where} uses {{{key}}}, which is not a matrix key (have: {have})"
                                 f"{_suggest(key, self.typed)}")
            self.used = True
            return str(self.typed[key])

        text = value.replace("{{", "\0").replace("}}", "\1")
        return _FIELD.sub(sub, text).replace("\0", "{").replace("\1", "}")


def _path_options(sdef: registry.StageDef) -> set[str]:
    hints = typing.get_type_hints(sdef.options)
    out = set()
    for name, hint in hints.items():
        if hint is Path or Path in typing.get_args(hint):
            out.add(name)
    return out


def _build_stage(
    index: int, table: Mapping[str, Any], cell: Mapping[str, tuple[str, Any]], base: Path,
    inputs: dict[str, Path],
) -> registry.Stage:
    """One ``[[stage]]`` table of one cell as a registry Stage (errors name stage and option)."""
    raw_use = table.get("use")
    if not isinstance(raw_use, str) or not raw_use:
        raise InputError(f"stage {index}: needs use = \"<stage name>\" (one of {', '.join(registry.names())})")
    # inputs substitute as their names (a model's stem), matrix values keep their TOML type
    fill = _Fill({k: shown if k in ("model", "pack") else typed for k, (shown, typed) in cell.items()})
    use = fill(raw_use, f"stage {index} ({raw_use}): use")
    label = f"stage {index} ({use})" if use == raw_use else f"stage {index} ({raw_use} = {use})"
    try:
        sdef = registry.get(use)
    except InputError as exc:
        raise InputError(f"{label}: {exc.message}") from None
    options = {k: fill(v, f"{label}: option {k!r}") for k, v in table.items() if k != "use"}
    for name in _path_options(sdef):
        if isinstance(options.get(name), str):
            options[name] = _resolve(options[name], base, f"{label}: option {name!r}")
    if use in INPUT_OPTIONS:
        option, axis = INPUT_OPTIONS[use]
        given = {k for k in options if options[k] is not None}
        if not given & {option, "sample"}:
            if axis not in cell:
                raise InputError(f"{label}: give {option} (or sample), or list {axis}s under [inputs]")
            _, typed = cell[axis]
            if typed is None:
                options["sample"] = cell[axis][0]
            else:
                options[option] = typed
        path = options.get(option)
        if isinstance(path, Path):
            if not path.exists():
                raise InputError(f"{label}: option {option!r}: {axis} not found: {path}")
            key = axis if axis not in inputs else f"{axis}{index}"
            inputs[key] = path
    return registry.Stage(use, registry.build_options(sdef, options, where=label))


# --- the plan ------------------------------------------------------------------------------


def _safe(text: str) -> str:
    # what texprep.batch accepts as a cell id: starts with a letter or digit
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).lstrip("._-").rstrip(".-") or "x"


def _settings(doc: Mapping[str, Any]) -> dict[str, Any]:
    settings = doc.get("settings", {})
    if not isinstance(settings, dict):
        raise InputError("settings must be a table")
    out: dict[str, Any] = {}
    for key, value in settings.items():
        if key not in SETTINGS:
            raise InputError(f"settings: unknown setting {key!r}{_suggest(key, SETTINGS)} (known: {', '.join(SETTINGS)})")
        if key in ("isolate", "overwrite") and not isinstance(value, bool):
            raise InputError(f"settings.{key}: expected true or false, got {value!r}")
        if key == "timeout" and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise InputError(f"settings.timeout: expected a number of seconds, got {value!r}")
        if key == "cache_dir":
            if not isinstance(value, str):
                raise InputError(f"settings.cache_dir: expected a path, got {value!r}")
            value = _resolve(value, Path.cwd(), "settings.cache_dir")
        out[key] = float(value) if key == "timeout" else value
    return out


def read_recipe(path: Path) -> dict[str, Any]:
    """The raw TOML of a recipe (InputError naming the file if missing or malformed)."""
    try:
        text = path.read_text("utf-8")
    except FileNotFoundError:
        raise InputError("recipe not found", path) from None
    except IsADirectoryError:
        raise InputError("recipe must be a .toml file, not a folder", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read recipe: {getattr(exc, 'strerror', None) or exc}", path) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", path) from None


def load_recipe(path: str | Path, overrides: Sequence[str] = (), out_dir: str | Path | None = None) -> RecipePlan:
    """Read, override, check and expand a recipe into its cells; nothing is written."""
    path = Path(path)
    doc = read_recipe(path)
    try:
        for item in overrides:
            apply_override(doc, item)
        return plan_from_dict(doc, base=path.resolve().parent, source=path, out_dir=out_dir)
    except InputError as exc:
        raise InputError(exc.message, exc.path or path) from None


def plan_from_dict(
    doc: Mapping[str, Any], *, base: Path, source: Path | None = None, out_dir: str | Path | None = None,
) -> RecipePlan:
    """The RecipePlan of a parsed recipe; relative input paths are taken from ``base``."""
    for key in doc:
        if key not in TOP_KEYS:
            raise InputError(f"unknown recipe key {key!r}{_suggest(key, TOP_KEYS)} (known: {', '.join(TOP_KEYS)})")
    name = doc.get("name", source.stem if source is not None else "recipe")
    if not isinstance(name, str) or not name:
        raise InputError(f"name must be a string, got {name!r}")
    template = doc.get("template", DEFAULT_TEMPLATE)
    if not isinstance(template, str):
        raise InputError(f"template must be a string such as {DEFAULT_TEMPLATE!r}, got {template!r}")
    if out_dir is None:
        output = doc.get("output", DEFAULT_OUTPUT)
        if not isinstance(output, str) or not output:
            raise InputError(f"output must be a folder path, got {output!r}")
        out = Path(expand_env(output, "output")).expanduser()  # relative to the current folder
    else:
        out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("output must be a folder, not a file", out)
    tables = doc.get("stage")
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise InputError("a recipe needs [[stage]] tables, e.g. [[stage]] use = \"load\"")
    ctx = RunContext(out_dir=out, name_template=template, **{"cache_dir": out / ".texprep-cache",
                                                              **_settings(doc)})
    axes = _axes(doc, base)
    cells: list[Cell] = []
    writers: dict[Path, str] = {}
    combos = itertools.product(*(values for _, values in axes)) if axes else [()]
    for combo in combos:
        cell_axes = {axis: item for (axis, _), item in zip(axes, combo, strict=True)}
        values = {axis: shown for axis, (shown, _) in cell_axes.items()}
        cell_id = "__".join(_safe(v) for v in values.values()) or _safe(name)
        inputs: dict[str, Path] = {}
        stages = tuple(_build_stage(i, t, cell_axes, base, inputs) for i, t in enumerate(tables, 1))
        cell_ctx = ctx.with_values(**values)
        outputs: list[Path] = []
        for i, stage in enumerate(stages, 1):
            try:
                outputs.extend(stage.outputs(cell_ctx))
            except InputError as exc:
                raise InputError(f"stage {i} ({stage.name}): {exc.message}") from None
        for p in outputs:
            if p in writers or p in outputs[: outputs.index(p)]:
                other = writers.get(p, cell_id)
                raise InputError(f"cells {other} and {cell_id} would both write {p}: put a matrix key "
                                 f"({', '.join('{' + a + '}' for a in values) or 'none'}) in the file-name template")
            writers[p] = cell_id
        cells.append(Cell(id=cell_id, values=values, inputs=inputs, stages=stages, outputs=tuple(outputs)))
    ids = [c.id for c in cells]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise InputError(f"two cells are both named {dup!r}: their matrix values differ only in characters "
                         "that file names cannot hold")
    return RecipePlan(name=name, source=source, out_dir=out, cells=tuple(cells), ctx=ctx, after=_batch_steps(doc))


def _batch_steps(doc: Mapping[str, Any]) -> tuple[registry.BatchStep, ...]:
    """The recipe's [[batch]] tables: batch-level steps run once after every cell (docs/recipes.md)."""
    tables = doc.get("batch", [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise InputError("batch must be [[batch]] tables, e.g. [[batch]] use = \"report.write\"")
    steps = []
    for i, table in enumerate(tables, 1):
        values = dict(table)
        use = values.pop("use", None)
        if not isinstance(use, str):
            raise InputError(f"batch {i}: needs use = \"NAME\" (a batch-level step)")
        try:
            steps.append(registry.make_batch(use, **values))
        except InputError as exc:
            raise InputError(f"batch {i} ({use}): {exc.message}") from None
    return tuple(steps)


# --- showing a plan ------------------------------------------------------------------------


def plan_dict(plan: RecipePlan) -> dict[str, Any]:
    """The plan as plain data (``texprep run --dry-run --json``)."""
    return {
        "recipe": plan.name,
        "source": None if plan.source is None else str(plan.source),
        "out_dir": str(plan.out_dir),
        "cells": [
            {"id": c.id, "values": dict(c.values), "inputs": {k: str(v) for k, v in c.inputs.items()},
             "stages": [{"use": s.name, **s.as_dict()} for s in c.stages],
             "outputs": [str(p) for p in c.outputs]}
            for c in plan.cells
        ],
    }


def describe(plan: RecipePlan) -> str:
    """The plan as text: one block per cell with its stages (options that differ from defaults)."""
    lines = [f"recipe {plan.name}: {len(plan.cells)} cell{'s' * (len(plan.cells) != 1)} -> {plan.out_dir}"]
    for c in plan.cells:
        lines.append(f"  {c.id}")
        for s in c.stages:
            defaults = registry.get(s.name).defaults()
            opts = ", ".join(f"{k}={v}" for k, v in s.as_dict().items()
                             if v != plain(defaults.get(k, object())))
            lines.append(f"    {s.name}" + (f" ({opts})" if opts else ""))
        for p in c.outputs:
            lines.append(f"    -> {p}")
    return "\n".join(lines)
