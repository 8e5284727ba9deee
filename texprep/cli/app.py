"""The typer app, the global --debug flag and the one place errors become exit codes."""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from typing import Any

import typer
from rich.console import Console

from texprep.errors import TexprepError

app = typer.Typer(
    name="texprep",
    help="Turn texture packs and 3D models into render-ready, measured glTF assets.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(soft_wrap=True)
err_console = Console(stderr=True, highlight=False, soft_wrap=True)
_state = {"debug": False}


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
) -> None:
    """texprep: ingest PBR packs, unwrap models, bake glTF, measure distortion."""
    _state["debug"] = debug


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
        except Exception as exc:  # an unexpected bug: still one line unless --debug
            if _state["debug"]:
                raise
            err_console.print(f"error: internal: {type(exc).__name__}: {exc} (rerun with --debug)", markup=False)
            raise typer.Exit(1) from None

    return wrapper


def emit_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, sort_keys=True, default=str) + "\n")
