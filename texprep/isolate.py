"""Run a picklable function in a child process so a native crash cannot kill the caller.

``run_isolated(func, *args, label=..., timeout=...)`` returns ``func(*args, **kwargs)``
computed in a fresh Python interpreter. A signal (SIGSEGV, SIGABRT, SIGKILL from the OOM
killer), an exit without a result, or a timeout becomes a one-line :class:`NativeCrash`; a
:class:`TexprepError` raised in the child is raised again as the same type; any other
exception becomes a :class:`TexprepError` carrying its message.

The child is ``python -c`` via subprocess rather than multiprocessing's 'spawn': spawn
re-imports the caller's ``__main__``, which breaks scripts without a ``__main__`` guard, and
'fork' is unsafe in a parent that runs threads. Call and result travel as pickles (protocol 5,
so numpy arrays go as raw buffers): the call on the child's stdin, the result on a pipe of its
own, so whatever the native code prints cannot corrupt it.
"""

from __future__ import annotations

import importlib
import os
import pickle
import selectors
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

from texprep.errors import NativeCrash, TexprepError

_PROTOCOL = 5
_WAIT_S = 5.0  # how long a child that sent its result (or died) may take to be reaped
_BOOT = (  # the parent's sys.path first, so the child imports what the parent imports
    "import pickle, sys; sys.path[:0] = pickle.load(sys.stdin.buffer); "
    "from texprep.isolate import _serve; _serve(int(sys.argv[1]))"
)


def _serve(result_fd: int) -> None:
    """Child side: read (func, args, kwargs) from stdin, write ("ok"|"error", payload) back."""
    try:
        func, args, kwargs = pickle.load(sys.stdin.buffer)
        msg: tuple = ("ok", func(*args, **kwargs))
    except BaseException as exc:  # noqa: BLE001 - everything must reach the parent as data
        msg = ("error", _describe(exc))
    try:
        data = pickle.dumps(msg, protocol=_PROTOCOL)
    except Exception as exc:  # an unpicklable result must not look like a crash
        data = pickle.dumps(("error", _describe(exc, "cannot send the result back: ")))
    with os.fdopen(result_fd, "wb") as out:
        out.write(data)


def _describe(exc: BaseException, prefix: str = "") -> dict[str, Any]:
    """A picklable summary of an exception (exception objects themselves may not pickle)."""
    ours = isinstance(exc, TexprepError)
    return {
        "module": type(exc).__module__,
        "qualname": type(exc).__qualname__,
        "ours": ours,
        "message": prefix + (exc.message if ours else str(exc)),
        "path": exc.path if ours else None,
        "traceback": "".join(traceback.format_exception(exc)),
    }


def _rebuild(info: dict[str, Any], label: str) -> TexprepError:
    """Turn a child's exception summary back into a TexprepError of the same class if we can."""
    if info["ours"]:
        cls: Any = TexprepError
        try:
            found: Any = importlib.import_module(info["module"])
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
        text = f": {info['message']}" if info["message"] else ""
        err = TexprepError(f"{label}: {info['qualname']}{text}")
    err.child_traceback = info["traceback"]  # kept for --debug output
    return err


def _exit_reason(returncode: int | None) -> str:
    if returncode is None:
        return "child process did not exit"
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = str(-returncode)
        hint = ", killed, maybe out of memory" if name == "SIGKILL" else ""
        return f"native crash (signal {name}{hint})"
    return f"child process exited with code {returncode} without a result"


def _feed(stream: Any, data: bytes) -> None:
    """Write the call to the child's stdin (a thread: a big call must not block the timeout)."""
    try:
        stream.write(data)
        stream.close()
    except (BrokenPipeError, OSError):
        pass  # the child died first; its exit status tells why


def _read_until_eof(fd: int, deadline: float | None) -> bytes | None:
    """Everything the child writes to ``fd``, or None if ``deadline`` passes first."""
    chunks = []
    with selectors.DefaultSelector() as sel:
        sel.register(fd, selectors.EVENT_READ)
        while True:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and (left <= 0 or not sel.select(left)):
                return None
            if left is None:
                sel.select()
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                return b"".join(chunks)
            chunks.append(chunk)


def run_isolated(
    func: Callable[..., Any],
    *args: Any,
    label: str,
    timeout: float | None = None,
    **kwargs: Any,
) -> Any:
    """Return ``func(*args, **kwargs)`` computed in a child process.

    ``func`` must be importable by name (a module-level function); it, the arguments and the
    result must pickle. ``label`` names the job in every error, e.g. ``"xatlas on 'spot'"``.
    ``timeout`` (seconds) bounds the child's whole run, start-up included; then it is killed.
    """
    if timeout is not None and not timeout > 0:
        raise ValueError(f"timeout must be > 0 seconds or None, got {timeout!r}")
    deadline = None if timeout is None else time.monotonic() + timeout
    call = pickle.dumps(list(sys.path), protocol=_PROTOCOL) + pickle.dumps(
        (func, args, kwargs), protocol=_PROTOCOL
    )
    read_fd, write_fd = os.pipe()
    try:
        proc = subprocess.Popen(
            [sys.executable, "-c", _BOOT, str(write_fd)],
            stdin=subprocess.PIPE,
            stdout=2,  # the child's prints go to our stderr, never into a caller's stdout
            pass_fds=(write_fd,),
        )
    except BaseException:
        os.close(read_fd)
        raise
    finally:
        os.close(write_fd)  # the parent keeps no write end, so a dead child reads as EOF
    feeder = threading.Thread(target=_feed, args=(proc.stdin, call), daemon=True)
    try:
        feeder.start()
        data = _read_until_eof(read_fd, deadline)
        if data is None:
            raise NativeCrash(f"{label}: timed out after {timeout:g} s")
        try:
            proc.wait(_WAIT_S)
        except subprocess.TimeoutExpired:
            pass
        try:
            status, payload = pickle.loads(data)
        except Exception:  # empty or cut short: the child died before it finished writing
            raise NativeCrash(f"{label}: {_exit_reason(proc.poll())}") from None
    finally:
        os.close(read_fd)
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        feeder.join(_WAIT_S)
    if status == "ok":
        return payload
    raise _rebuild(payload, label)
