"""Every command reaches its work through the one runner: each ``texprep/cli/*_cmd.py`` command
function, followed through the functions it calls (ast, lazy imports included), reaches
``texprep.registry.run`` or ``texprep.batch.run_batch`` (issue 19, "done when")."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

import texprep

ROOT = Path(texprep.__file__).parent
RUNNERS = {("texprep.registry", "run"), ("texprep.batch.run", "run_batch")}
COMMANDS = sorted(p.stem for p in (ROOT / "cli").glob("*_cmd.py"))


def _module_file(module: str) -> Path | None:
    if not module.startswith("texprep"):
        return None
    base = ROOT.parent.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _absolute(module: str, node: ast.ImportFrom) -> str:
    """The module an ``from .x import y`` names, from inside ``module``."""
    if not node.level:
        return node.module or ""
    is_package = _module_file(module) is not None and _module_file(module).name == "__init__.py"
    parts = module.split(".")
    package = parts if is_package else parts[:-1]
    package = package[:len(package) - node.level + 1]
    return ".".join([*package, *([node.module] if node.module else [])])


@functools.cache
def _parse(module: str) -> tuple[dict[str, ast.AST], dict[str, tuple[str, str | None]]]:
    """(qualified name -> def node, module-level imports: alias -> (module, name or None))."""
    path = _module_file(module)
    if path is None:
        return {}, {}
    tree = ast.parse(path.read_text("utf-8"))
    defs: dict[str, ast.AST] = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            defs[node.name] = node
        elif isinstance(node, ast.ClassDef):
            defs[node.name] = node
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    defs[f"{node.name}.{item.name}"] = item
    return defs, _imports(module, tree.body)


def _imports(module: str, body) -> dict[str, tuple[str, str | None]]:
    found: dict[str, tuple[str, str | None]] = {}
    for node in body:
        for sub in ast.walk(node) if not isinstance(node, (ast.FunctionDef, ast.ClassDef)) else ():
            if isinstance(sub, ast.Import):
                for a in sub.names:
                    found[a.asname or a.name.split(".")[0]] = (a.name if a.asname else a.name.split(".")[0], None)
            elif isinstance(sub, ast.ImportFrom):
                src = _absolute(module, sub)
                for a in sub.names:
                    found[a.asname or a.name] = (src, a.name)
    return found


def _resolve(module: str, name: str) -> tuple[str, str] | None:
    """``module.name`` as (module, qualified def name), following re-exports and submodules."""
    for _ in range(8):
        defs, imports = _parse(module)
        if name in defs:
            return module, name
        head = name.split(".")[0]
        if head not in imports:
            return None
        src, attr = imports[head]
        rest = name.split(".")[1:]
        if attr is None:  # import texprep.x as y
            if not rest:
                return None
            module, name = src, ".".join(rest)
        elif _module_file(f"{src}.{attr}") is not None:  # from texprep import registry
            if not rest:
                return None
            module, name = f"{src}.{attr}", ".".join(rest)
        else:
            module, name = src, ".".join([attr, *rest])
    return None


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def _edges(module: str, qual: str) -> set[tuple[str, str]]:
    """The texprep defs a def refers to (calls and references: a handler class passed on)."""
    defs, imports = _parse(module)
    node = defs[qual]
    local = dict(imports)
    local.update(_imports(module, [n for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom))]))
    cls = qual.split(".")[0] if "." in qual else None
    out: set[tuple[str, str]] = set()
    if isinstance(node, ast.ClassDef):  # a class: every method of it may run
        return {(module, q) for q in defs if q.startswith(f"{node.name}.")}
    for sub in ast.walk(node):
        name = _dotted(sub) if isinstance(sub, (ast.Name, ast.Attribute)) else None
        if name is None:
            continue
        if cls and name.startswith(("self.", "cls.")):
            name = f"{cls}.{name.split('.', 1)[1]}"
        head = name.split(".")[0]
        if head in local and head not in defs:
            src, attr = local[head]
            rest = name.split(".")[1:]
            target = (src, ".".join([attr, *rest]) if attr else ".".join(rest))
            if attr and _module_file(f"{src}.{attr}") is not None:
                target = (f"{src}.{attr}", ".".join(rest))
            found = _resolve(*target) if target[1] else None
        else:
            found = _resolve(module, name) if name.split(".")[0] in defs or name in defs else None
        if found is not None:
            out.add(found)
        if (target_name := _runner(local, name)) is not None:
            out.add(target_name)
    return out


def _runner(local: dict[str, tuple[str, str | None]], name: str) -> tuple[str, str] | None:
    head, *rest = name.split(".")
    if head not in local:
        return None
    src, attr = local[head]
    full = ".".join([src, *([attr] if attr else []), *rest])
    for mod, fn in RUNNERS:
        if full in (f"{mod}.{fn}", f"texprep.batch.{fn}" if fn == "run_batch" else ""):
            return mod, fn
    return None


def reaches_runner(module: str, qual: str, depth: int = 12) -> list[tuple[str, str]] | None:
    """The call path from ``module.qual`` to registry.run / run_batch, or None."""
    seen = {(module, qual)}
    frontier: list[list[tuple[str, str]]] = [[(module, qual)]]
    for _ in range(depth):
        nxt = []
        for path in frontier:
            for edge in sorted(_edges(*path[-1])):
                if edge in RUNNERS:
                    return [*path, edge]
                if edge not in seen and edge[0] in _MODULES:
                    seen.add(edge)
                    nxt.append([*path, edge])
        frontier = nxt
    return None


_MODULES = {".".join(p.relative_to(ROOT.parent).with_suffix("").parts).removesuffix(".__init__")
            for p in ROOT.rglob("*.py")}


def _command_functions(stem: str) -> list[str]:
    defs, _ = _parse(f"texprep.cli.{stem}")
    out = []
    for qual, node in defs.items():
        if isinstance(node, ast.FunctionDef) and any(
            _dotted(d.func if isinstance(d, ast.Call) else d) in ("app.command", "app.callback") for d in node.decorator_list
        ):
            out.append(qual)
    return out


def test_every_command_file_is_walked():
    assert {"render_cmd", "report_cmd", "optimize_cmd", "view_cmd", "transfer_cmd", "unwrap_cmd", "bake_cmd",
            "ingest_cmd", "demo_cmd", "run_cmd"} <= set(COMMANDS)
    for stem in COMMANDS:
        assert _command_functions(stem), f"{stem}: no @app.command function found"


@pytest.mark.parametrize("stem", COMMANDS)
def test_each_command_reaches_its_work_through_the_runner(stem):
    for qual in _command_functions(stem):
        path = reaches_runner(f"texprep.cli.{stem}", qual)
        assert path is not None, f"texprep {qual}: never reaches registry.run or run_batch"


def test_the_walk_can_fail():
    # the plain functions one level down do not run stage lists: the walk must say so
    assert reaches_runner("texprep.render.scene", "render") is None
    assert reaches_runner("texprep.web.run", "optimize_file") is None
    assert reaches_runner("texprep.render.job", "render_file") is not None
