"""The Dask executor: each cell is one task on a dask.distributed cluster.

``scheduler`` is an address (``tcp://host:8786``), a ``distributed.Client`` or a cluster object
(``LocalCluster``, dask-jobqueue, dask-kubernetes: anything with ``scheduler_address``); None
starts a LocalCluster of worker processes here for the run. The workers must see the inputs
and the output folder at the same paths and run the same texprep version (docs/batch.md).
"""

from __future__ import annotations

import contextlib
import os
import socket
import struct
import threading
import time
import uuid
from collections.abc import Sequence
from dataclasses import fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from texprep import __version__
from texprep.batch.cell import Cell
from texprep.batch.executor import OnDone, default_workers, failed_record, input_bytes
from texprep.batch.worker import one_line, run_cell_checked, shippable
from texprep.context import RunContext
from texprep.errors import InputError, require
from texprep.registry import Stage

CONNECT_TIMEOUT_S = 5.0  # the whole handshake (connect, greeting, client registration), not a hang
SCHEMES = ("tcp", "tls")  # what texprep probes and ships cells over; ucx/ws/inproc are refused
DEFAULT_PORT = 8786
GREETING_MAX = 1 << 16  # a scheduler greets with about 60 bytes; more is not a Dask server


class DaskSession:
    """A connected Client (made before anything is written) and what to close after the run."""

    def __init__(self, scheduler: Any, workers: int | None) -> None:
        self.distributed = require("distributed", "dask")
        self.client, self._owned = _connect(self.distributed, scheduler, workers)

    def close(self) -> None:
        for thing in self._owned:  # ours only, never the caller's Client or cluster
            with contextlib.suppress(Exception):
                thing.close()

    def run(self, cells: Sequence[tuple[int, Cell]], ctx: RunContext, on_done: OnDone) -> None:
        """Submit every cell (pure=False, keyed by cell id); hand each record over as it lands."""
        client, distributed = self.client, self.distributed
        ctx = absolute_ctx(ctx.shippable())  # a worker's working folder is not ours
        cells = [(index, absolute_cell(cell)) for index, cell in cells]
        run_id = uuid.uuid4().hex[:8]  # keys stay unique when one scheduler serves many runs
        futures: dict[Any, tuple[int, Cell]] = {}
        try:
            for index, cell in cells:
                fut = client.submit(
                    run_cell_checked, shippable(cell), ctx, __version__,
                    key=f"texprep-cell-{cell.id}-{run_id}", pure=False,
                    priority=input_bytes(cell),  # the heaviest cells start first
                )
                futures[fut] = (index, cell)
            for fut in distributed.as_completed(list(futures)):
                index, cell = futures[fut]
                try:
                    record = fut.result()
                except Exception as exc:  # KilledWorker (it died, also on retries), a lost connection
                    record = failed_record(cell, ctx, f"dask: {one_line(exc)}")
                record = outputs_seen(record, cell, ctx)
                on_done(index, record)
                fut.release()
        except BaseException:
            with contextlib.suppress(Exception):
                client.cancel(list(futures), force=True)
            raise


def _absolute(path: Any) -> Any:
    return Path(os.path.abspath(path)) if isinstance(path, Path) else path


def absolute_ctx(ctx: RunContext) -> RunContext:
    """``ctx`` with its output and cache folders absolute (as this process sees them)."""
    return replace(ctx, out_dir=_absolute(ctx.out_dir), cache_dir=_absolute(ctx.cache_dir))


def absolute_cell(cell: Cell) -> Cell:
    """``cell`` with absolute inputs, outputs and path options, so every worker writes where we look."""
    stages = []
    for stage in cell.stages:
        opts = stage.options
        if is_dataclass(opts):
            changed = {f.name: _absolute(getattr(opts, f.name)) for f in fields(opts)
                       if isinstance(getattr(opts, f.name), Path) and not getattr(opts, f.name).is_absolute()}
            opts = replace(opts, **changed) if changed else opts
        stages.append(Stage(stage.name, opts))
    return replace(
        shippable(cell), inputs={k: _absolute(Path(v)) for k, v in cell.inputs.items()},
        outputs=tuple(_absolute(Path(p)) for p in cell.outputs), stages=tuple(stages),
    )


def outputs_seen(record: dict[str, Any], cell: Cell, ctx: RunContext) -> dict[str, Any]:
    """An ok record whose outputs are not here, at the size the worker wrote, becomes a failure.

    A worker on another machine may not share the output folder: its "ok" must not be trusted.
    """
    if record.get("status") != "ok":
        return record
    for item in record.get("outputs", []):
        path = Path(item["path"])
        path = path if path.is_absolute() else Path(ctx.out_dir or ".") / path
        try:
            seen = path.stat().st_size == item["bytes"]
        except OSError:
            seen = False
        if not seen:
            return failed_record(cell, ctx, f"{path}: the worker wrote this output but it is not here "
                                            "(the workers must see the output folder at the same path)")
    return record


def _connect(distributed: Any, scheduler: Any, workers: int | None) -> tuple[Any, list[Any]]:
    if isinstance(scheduler, distributed.Client):
        return scheduler, []
    if scheduler is None:
        cluster = distributed.LocalCluster(
            n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
            dashboard_address=None,
        )
        client = distributed.Client(cluster)
        return client, [client, cluster]
    deadline = time.monotonic() + CONNECT_TIMEOUT_S
    address = getattr(scheduler, "scheduler_address", scheduler)
    if not isinstance(address, str):
        raise InputError(f"scheduler must be an address such as tcp://host:8786, a Client or a cluster, got {scheduler!r}")
    target = scheduler  # a cluster object goes to distributed as it is
    if isinstance(scheduler, str):
        address = target = check_address(scheduler)
        probe(address, deadline)  # a silent or foreign server fails here, before distributed reads it

    def make() -> Any:
        return distributed.Client(target, timeout=max(deadline - time.monotonic(), 0.1))

    client = _bounded(make, deadline, address)
    return client, [client]


def check_address(address: str) -> str:
    """``address`` with its scheme (``host:port`` means tcp://); other schemes are refused."""
    text = address.strip()
    scheme, sep, loc = text.partition("://")
    if not sep:
        scheme, loc = "tcp", text
    if scheme not in SCHEMES:
        raise InputError(f"{address!r} is not a Dask scheduler address texprep supports: "
                         f"use tcp://host:port or tls://host:port, not {scheme}://")
    _host_port(address, loc)
    return f"{scheme}://{loc}"


def _host_port(address: str, loc: str) -> tuple[str, int]:
    host, _, port = loc.rpartition(":") if loc.rpartition(":")[2].isdigit() else (loc, "", "")
    host = host.strip("[]") if host.startswith("[") else host
    if not host or "/" in host or (port and not 0 < int(port) < 65536):
        raise InputError(f"{address!r} is not a Dask scheduler address: expected tcp://host:port")
    return host, int(port) if port else DEFAULT_PORT


def _no_answer(address: str, what: str) -> InputError:
    return InputError(f"the Dask scheduler {address} did not answer within {CONNECT_TIMEOUT_S:g} s ({what})")


def _recv(sock: socket.socket, n: int, deadline: float) -> bytes | None:
    """Exactly ``n`` bytes, fewer if the peer closed, None if ``deadline`` passed first."""
    data = b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        sock.settimeout(left)
        try:
            chunk = sock.recv(n - len(data))
        except TimeoutError:
            return None
        if not chunk:
            break
        data += chunk
    return data


def probe(address: str, deadline: float) -> None:
    """Connect to ``address`` and read a Dask greeting by ``deadline`` (tcp://; tls:// connects only).

    A Dask server sends its handshake first: an 8-byte length, then msgpack frames naming its
    pickle protocol. Anything else (silence, an HTTP reply, a 2^62-byte length) is refused
    here, so distributed never allocates what a foreign server claims or waits on it forever.
    """
    scheme, _, loc = address.partition("://")
    host, port = _host_port(address, loc)
    left = deadline - time.monotonic()
    try:
        sock = socket.create_connection((host, port), timeout=max(left, 0.01))
    except TimeoutError:
        raise _no_answer(address, "no TCP connection") from None
    except OSError as exc:
        raise _no_answer(address, exc.strerror or str(exc)) from None
    with sock:
        if scheme != "tcp":
            return  # the greeting is inside TLS: _bounded still limits the rest
        head = _recv(sock, 8, deadline)
        if head is None:
            raise _no_answer(address, "it accepted the connection but sent no Dask handshake: a stopped "
                                      "scheduler, or another server such as the dashboard")
        (size,) = struct.unpack("<Q", head.ljust(8, b"\0"))
        if len(head) < 8 or not 8 < size <= GREETING_MAX or head.startswith(b"HTTP/"):
            what = "an HTTP reply" if head.startswith(b"HTTP/") else (
                "it closed the connection" if len(head) < 8 else f"a first frame of {size} bytes")
            raise InputError(f"{address} is not a Dask scheduler: it answered with {what}, not a Dask handshake")
        body = _recv(sock, size, deadline)
        if body is None:
            raise _no_answer(address, "its handshake stopped half-way")
        if not _greeting(body):
            raise InputError(f"{address} is not a Dask scheduler: its first message is not a Dask handshake")


def _greeting(body: bytes) -> bool:
    """``body`` is frames (count, lengths, payloads) whose last one is a msgpack handshake dict."""
    import msgpack  # a dependency of distributed

    try:
        (count,) = struct.unpack_from("<Q", body)
        if not 0 < count <= 16:
            return False
        sizes = struct.unpack_from(f"<{count}Q", body, 8)
        start = 8 * (count + 1)
        if start + sum(sizes) != len(body):
            return False
        info = msgpack.loads(body[len(body) - sizes[-1]:])
    except (struct.error, ValueError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError):
        return False
    return isinstance(info, dict) and "pickle-protocol" in info


def _bounded(make: Any, deadline: float, address: Any) -> Any:
    """``make()`` (a Client) in a thread; past ``deadline`` (+1 s for its own timeout) refuse.

    A Client whose handshake outlives the bound is closed when it finally returns.
    """
    box: dict[str, Any] = {}
    lock = threading.Lock()

    def work() -> None:
        try:
            value = make()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller below
            box["error"] = exc
            return
        with lock:
            if box.get("abandoned"):
                with contextlib.suppress(Exception):
                    value.close()
            else:
                box["value"] = value

    thread = threading.Thread(target=work, name="texprep-dask-connect", daemon=True)
    thread.start()
    thread.join(max(deadline - time.monotonic(), 0) + 1.0)
    with lock:
        if "value" in box:
            return box["value"]
        box["abandoned"] = True
    exc = box.get("error")
    if exc is None:
        raise _no_answer(address, "the client handshake did not finish")
    if isinstance(exc, ValueError):  # e.g. an unknown scheme in a cluster's address
        raise InputError(f"{address!r} is not a Dask scheduler address: {' '.join(str(exc).split())}") from None
    if isinstance(exc, (OSError, TimeoutError)):
        raise _no_answer(address, "connection failed") from None
    raise exc
