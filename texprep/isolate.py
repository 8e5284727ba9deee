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

Bounded: every child has a timeout (``DEFAULT_TIMEOUT_S``, or ``$TEXPREP_CHILD_TIMEOUT``;
``timeout=math.inf`` for none). A child never outlives its parent: it starts in a session of
its own, asks the kernel (Linux ``PR_SET_PDEATHSIG``) for SIGTERM when the parent dies, and
forks the worker off a small guard that, on that signal, kills the worker and removes the
child's private temporary folder (its TMPDIR). Folders left by a killed process group (no
process holds their flock any more) are removed by the next run_isolated. Rules: docs/loading.md, "Child processes".
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import pickle
import selectors
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from typing import Any

from texprep.errors import InputError, NativeCrash, TexprepError
from texprep.process import LOCK, sweep_stale

_PROTOCOL = 5
_WAIT_S = 5.0  # how long a child that sent its result (or died) may take to be reaped
DEFAULT_TIMEOUT_S = 1800.0  # 30 min: far above any real unwrap or load, far below "forever"
TIMEOUT_ENV = "TEXPREP_CHILD_TIMEOUT"
_TMP_PREFIX = "texprep-child-"
_PR_SET_PDEATHSIG = 1
_BOOT = (  # the parent's sys.path first, so the child imports what the parent imports
    "import pickle, sys; sys.path[:0] = pickle.load(sys.stdin.buffer); "
    "from texprep.isolate import _boot; _boot(sys.argv[1:])"
)


def child_timeout() -> float:
    """The default child timeout in seconds: $TEXPREP_CHILD_TIMEOUT or DEFAULT_TIMEOUT_S."""
    raw = os.environ.get(TIMEOUT_ENV, "").strip()
    if not raw:
        return DEFAULT_TIMEOUT_S
    try:
        value = float(raw)
    except ValueError:
        value = 0.0
    if not value > 0:
        raise InputError(f"{TIMEOUT_ENV}={raw!r} is not a positive number of seconds")
    return value


def _die_with_parent(parent: int, sig: int) -> None:
    """Ask the kernel to send ``sig`` when our parent dies; exit now if it already has."""
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    if os.getppid() != parent:  # died before prctl took effect: nobody is waiting for us
        os._exit(1)


def _boot(argv: list[str]) -> None:
    """Child side: a guard process that forks the worker, then waits for it or for the signal
    that the parent died; either way the private temporary folder goes with it."""
    result_fd, parent, tmp = int(argv[0]), int(argv[1]), argv[2]
    _die_with_parent(parent, signal.SIGTERM)
    if len(argv) > 3 and argv[3]:  # the call's module, imported while the parent still works
        with contextlib.suppress(Exception):  # a failing import is reported by the call itself
            importlib.import_module(argv[3])
    if not hasattr(os, "fork"):  # pragma: no cover - not POSIX: no guard
        _serve(result_fd)
        return
    guard = os.getpid()
    worker = [0]  # set after the fork; the handler is installed first so no signal is missed

    def stop(signum: int, _frame: object) -> None:
        if worker[0]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(worker[0], signal.SIGKILL)
        shutil.rmtree(tmp, ignore_errors=True)
        os._exit(128 + signum)

    stops = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)
    for sig in stops:
        signal.signal(sig, stop)
    pid = os.fork()
    if pid == 0:
        for sig in stops:
            signal.signal(sig, signal.SIG_DFL)
        _die_with_parent(guard, signal.SIGKILL)  # native code cannot block a SIGKILL
        code = 0
        try:
            _serve(result_fd)
        except BaseException:  # noqa: BLE001 - the result pipe already tells the parent
            code = 1
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                sys.stderr.flush()
            os._exit(code)
    worker[0] = pid
    os.close(result_fd)  # only the worker writes the result: its death is the parent's EOF
    os.close(0)
    _, status = os.waitpid(pid, 0)
    shutil.rmtree(tmp, ignore_errors=True)
    if os.WIFSIGNALED(status):  # die the same way, so the parent names the signal
        sig = os.WTERMSIG(status)
        with contextlib.suppress(Exception):
            import resource

            resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        signal.signal(sig, signal.SIG_DFL)
        os.kill(guard, sig)
    os._exit(os.WEXITSTATUS(status) if os.WIFEXITED(status) else 1)


def _sweep_stale() -> None:
    """Remove the temporary folders of children that are all gone (a killed process group): the
    parent, the guard and the worker share the flock on a folder's ``.lock`` while any lives."""
    if os.name == "posix":
        sweep_stale(tempfile.gettempdir(), _TMP_PREFIX)


_STOPS = ("SIGINT", "SIGTERM", "SIGHUP")


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Python signal handlers (^C's KeyboardInterrupt, texprep's SIGTERM) run after the block.

    Handlers run in the main thread only, so only there can one fire inside the block.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple[int, Any]] = []
    saved = {}
    for name in _STOPS:
        sig = getattr(signal, name, None)
        handler = signal.getsignal(sig) if sig is not None else None
        if callable(handler):
            saved[sig] = handler
            signal.signal(sig, lambda signum, frame: caught.append((signum, frame)))
    try:
        yield
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        for signum, frame in caught[:1]:  # raises now (KeyboardInterrupt), the block being done
            saved[signum](signum, frame)


def _lock_folder(tmp: str) -> int:
    """An fd holding the flock that marks ``tmp`` as in use (-1 where flock does not exist)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return -1
    fd = os.open(os.path.join(tmp, LOCK), os.O_CREAT | os.O_RDWR, 0o600)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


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
    None means child_timeout() (30 min, or $TEXPREP_CHILD_TIMEOUT); math.inf means no limit.
    """
    with Child(func.__module__, timeout=timeout) as child:
        return child.call(func, *args, label=label, **kwargs)


class Child:
    """An isolated child started ahead of its one call, so its start-up (a fresh interpreter,
    ``module``'s imports) overlaps the caller's work: ``with Child(mod) as c: ...; c.call(f, x)``.

    The timeout runs from the start; leaving the ``with`` kills a child that was never called.
    """

    def __init__(self, module: str | None = None, *, timeout: float | None = None) -> None:
        if timeout is None:
            timeout = child_timeout()
        if not timeout > 0:
            raise ValueError(f"timeout must be > 0 seconds or None, got {timeout!r}")
        self.timeout = timeout
        self.deadline = None if math.isinf(timeout) else time.monotonic() + timeout
        _sweep_stale()
        self.tmp = tempfile.mkdtemp(prefix=f"{_TMP_PREFIX}{os.getpid()}-")
        self.lock_fd = _lock_folder(self.tmp)  # inherited by guard and worker: held while any of us lives
        env = dict(os.environ, TMPDIR=self.tmp, TEMP=self.tmp, TMP=self.tmp)
        self.read_fd, write_fd = os.pipe()
        self.proc: subprocess.Popen | None = None
        self.called = False
        try:
            with _signals_deferred():  # a ^C inside Popen would lose the child's pid: an orphan
                self.proc = subprocess.Popen(
                    [sys.executable, "-c", _BOOT, str(write_fd), str(os.getpid()), self.tmp, module or ""],
                    stdin=subprocess.PIPE,
                    stdout=2,  # the child's prints go to our stderr, never into a caller's stdout
                    pass_fds=(write_fd,) if self.lock_fd < 0 else (write_fd, self.lock_fd),
                    env=env,
                    start_new_session=True,  # its own process group: one killpg reaches the worker too
                )
            with contextlib.suppress(BrokenPipeError, OSError):  # died at once: call() says how
                self.proc.stdin.write(pickle.dumps(list(sys.path), protocol=_PROTOCOL))  # type: ignore[union-attr]
                self.proc.stdin.flush()  # type: ignore[union-attr]
        except BaseException:
            self.close()
            raise
        finally:
            os.close(write_fd)  # the parent keeps no write end, so a dead child reads as EOF

    def __enter__(self) -> Child:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def call(self, func: Callable[..., Any], *args: Any, label: str, **kwargs: Any) -> Any:
        """``func(*args, **kwargs)`` in the child (once); its errors and crashes as in run_isolated."""
        if self.called or self.proc is None:
            raise RuntimeError("a Child runs one call")
        self.called = True
        proc = self.proc
        call = pickle.dumps((func, args, kwargs), protocol=_PROTOCOL)
        feeder = threading.Thread(target=_feed, args=(proc.stdin, call), daemon=True)
        try:
            feeder.start()
            data = _read_until_eof(self.read_fd, self.deadline)
            if data is None:
                raise NativeCrash(f"{label}: timed out after {self.timeout:g} s")
            try:
                proc.wait(_WAIT_S)
            except subprocess.TimeoutExpired:
                pass
            try:
                status, payload = pickle.loads(data)
            except Exception:  # empty or cut short: the child died before it finished writing
                raise NativeCrash(f"{label}: {_exit_reason(proc.poll())}") from None
        finally:
            self.close()
            with contextlib.suppress(RuntimeError):  # ^C inside feeder.start(): never started
                feeder.join(_WAIT_S)
        if status == "ok":
            return payload
        raise _rebuild(payload, label)

    def close(self) -> None:
        """Kill the child's process group if it still runs; remove its folder (idempotent)."""
        if self.read_fd >= 0:
            os.close(self.read_fd)
            self.read_fd = -1
        proc, self.proc = self.proc, None
        if proc is not None:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(proc.pid, signal.SIGKILL)  # guard and worker alike
                proc.kill()
            proc.wait()
            if not self.called and proc.stdin is not None:
                with contextlib.suppress(OSError):
                    proc.stdin.close()
        shutil.rmtree(self.tmp, ignore_errors=True)
        if self.lock_fd >= 0:
            os.close(self.lock_fd)
            self.lock_fd = -1
