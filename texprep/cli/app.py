"""The typer app, the global --debug flag and the one place errors become exit codes."""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from typing import Any

import typer
from rich.console import Console
from typer.core import TyperGroup

from texprep.errors import TexprepError, one_line

_state = {"debug": False}


def printable(text: Any) -> Any:
    """``text`` with undecodable file-name bytes (surrogates) shown as \\xff, so it can print."""
    if not isinstance(text, str):
        return text
    return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


class _Console(Console):
    """A rich Console that prints non-UTF-8 file names instead of raising UnicodeEncodeError."""

    def print(self, *objects: Any, **kwargs: Any) -> None:  # type: ignore[override]
        super().print(*(printable(o) for o in objects), **kwargs)


class _Group(TyperGroup):
    """Accepts --debug anywhere on the command line, not only before the command."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:  # typer's own click.Context
        end = args.index("--") if "--" in args else len(args)
        _state["debug"] = "--debug" in args[:end]
        args = [a for i, a in enumerate(args) if i >= end or a != "--debug"]
        return super().parse_args(ctx, args)


app = typer.Typer(
    name="texprep",
    help="Turn texture packs and 3D models into render-ready, measured glTF assets.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=_Group,
)
# emoji off: a file named "a:fire:b.obj" prints as it is (and rich's emoji table is not loaded)
console = _Console(soft_wrap=True, emoji=False)
err_console = _Console(stderr=True, highlight=False, soft_wrap=True, emoji=False)


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors (anywhere on the line)."),
) -> None:
    """texprep: ingest PBR packs, unwrap models, bake glTF, measure distortion."""
    _state["debug"] = _state["debug"] or debug


def handle_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    """Turn TexprepError (and any crash) into one line on stderr and a non-zero exit."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except typer.Exit:
            raise
        except TexprepError as exc:
            if _state["debug"]:
                raise
            err_console.print(f"error: {exc}", markup=False)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            err_console.print("interrupted", markup=False)
            raise typer.Exit(130) from None
        except OSError as exc:  # the environment (disk, permissions, names), not a bug: exit 2
            if _state["debug"]:
                raise
            err_console.print(f"error: {one_line(exc)}", markup=False)
            raise typer.Exit(2) from None
        except Exception as exc:  # an unexpected bug: still one line unless --debug
            if _state["debug"]:
                raise
            err_console.print(f"error: {one_line(exc)} (rerun with --debug)", markup=False)
            raise typer.Exit(1) from None

    return wrapper


def emit_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")  # ASCII: surrogates escaped
