"""The Dask handshake, bounded and checked: which addresses texprep takes, and a first read of
the scheduler's greeting before distributed reads a byte (docs/batch.md, "Dask details").

distributed's own connect timeout covers the TCP connect, not what follows: a stopped scheduler
or a silent server held ``run`` for minutes, and a length prefix from a foreign server (an HTTP
reply read as 8 bytes, 2^62) made it allocate exabytes. Hence this hand-written probe of the
one message every Dask server sends first.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import threading
import time
from typing import Any

from texprep.errors import InputError

CONNECT_TIMEOUT_S = 5.0  # the whole handshake (connect, greeting, client registration), not a hang
SCHEMES = ("tcp", "tls")  # what texprep probes and ships cells over; ucx/ws/inproc are refused
DEFAULT_PORT = 8786
GREETING_MAX = 1 << 16  # a scheduler greets with about 60 bytes; more is not a Dask server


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


def bounded(make: Any, deadline: float, address: Any) -> Any:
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
