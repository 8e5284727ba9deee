"""Run a picklable function in a child process so a native crash cannot kill the caller.

``run_isolated(func, *args, label=..., timeout=...)`` returns ``func(*args, **kwargs)``
computed in a fresh 'spawn' child. A signal (SIGSEGV, SIGABRT, SIGKILL from the OOM killer),
an exit without a result, or a timeout becomes a one-line :class:`NativeCrash`; a
:class:`TexprepError` raised in the child is raised again as the same type; any other
exception becomes a :class:`TexprepError` carrying its message.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import signal
import traceback
from collections.abc import Callable
from typing import Any

from texprep.errors import NativeCrash, TexprepError

# spawn, not fork: forking a parent that runs threads (BLAS, GUI, loggers) can deadlock the child
_START_METHOD = "spawn"
_JOIN_GRACE_S = 5.0


def _child_main(conn: Any, func: Callable[..., Any], args: tuple, kwargs: dict) -> None:
    """Child entry point: send ("ok", result) or ("error", description) back, then exit."""
    try:
        msg: tuple = ("ok", func(*args, **kwargs))
    except BaseException as exc:  # noqa: BLE001 - everything must reach the parent as data
        msg = ("error", _describe(exc))
    try:
        conn.send(msg)
    except Exception as exc:  # an unpicklable result must not look like a crash
        conn.send(("error", _describe(exc, prefix="cannot send the result back: ")))
    finally:
        conn.close()


def _describe(exc: BaseException, prefix: str = "") -> dict[str, Any]:
    """A picklable summary of an exception (exception objects themselves may not pickle)."""
    is_ours = isinstance(exc, TexprepError)
    return {
        "module": type(exc).__module__,
        "qualname": type(exc).__qualname__,
        "ours": is_ours,
        "message": prefix + (exc.message if is_ours else str(exc)),
        "path": getattr(exc, "path", None) if is_ours else None,
        "traceback": "".join(traceback.format_exception(exc)),
    }


def _rebuild(info: dict[str, Any], label: str) -> TexprepError:
    """Turn a child's exception summary back into a TexprepError of the same class if we can."""
    if info["ours"]:
        cls: type = TexprepError
        try:
            found = importlib.import_module(info["module"])
            for part in info["qualname"].split("."):
                found = getattr(found, part)
            if isinstance(found, type) and issubclass(found, TexprepError):
                cls = found
        except (ImportError, AttributeError):
            pass
        err = cls.__new__(cls)
        # bypass subclass __init__ signatures (MissingExtra takes other arguments)
        TexprepError.__init__(err, info["message"], info["path"])
    else:
        name = info["qualname"]
        err = TexprepError(
            f"{label}: {name}: {info['message']}" if info["message"] else f"{label}: {name}"
        )
    err.child_traceback = info["traceback"]  # kept for --debug output
    return err


def _exit_reason(exitcode: int | None) -> str:
    if exitcode is None:
        return "did not exit"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        hint = ", killed, maybe out of memory" if name == "SIGKILL" else ""
        return f"native crash (signal {name}{hint})"
    return f"child process exited with code {exitcode} without a result"


def _stop(proc: Any, grace: float) -> None:
    """Let the child exit for ``grace`` seconds, then kill and reap it: no zombie, no orphan."""
    if proc.pid is None:  # never started
        return
    proc.join(grace)
    if proc.is_alive():
        proc.kill()
        proc.join(_JOIN_GRACE_S)


def run_isolated(
    func: Callable[..., Any],
    *args: Any,
    label: str,
    timeout: float | None = None,
    **kwargs: Any,
) -> Any:
    """Return ``func(*args, **kwargs)`` computed in a child process.

    ``func``, the arguments and the result must pickle (numpy arrays do, efficiently);
    ``func`` must be importable by name (a module-level function). ``label`` names the job
    in every error, e.g. ``"xatlas on spot.obj"``. ``timeout`` (seconds) bounds the child's
    whole run, start-up included; on expiry the child is killed.
    """
    if timeout is not None and not timeout > 0:
        raise ValueError(f"timeout must be > 0 seconds or None, got {timeout!r}")
    ctx = mp.get_context(_START_METHOD)
    recv_conn, send_conn = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child_main, args=(send_conn, func, args, kwargs))
    grace = 0.0  # kill at once unless a result (or a death) arrived
    try:
        proc.start()
        send_conn.close()  # the parent keeps no write end, so a dead child reads as EOF
        if not recv_conn.poll(timeout):
            raise NativeCrash(f"{label}: timed out after {timeout:g} s")
        grace = _JOIN_GRACE_S
        try:
            status, payload = recv_conn.recv()
        except (EOFError, OSError):
            proc.join(_JOIN_GRACE_S)
            raise NativeCrash(f"{label}: {_exit_reason(proc.exitcode)}") from None
    finally:
        send_conn.close()
        recv_conn.close()
        _stop(proc, grace)
    if status == "ok":
        return payload
    raise _rebuild(payload, label)
