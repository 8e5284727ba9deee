"""The Dask handshake is bounded and checked: silent, stopped and foreign servers are one line, exit 2.

Each server is a loopback socket started here, in a thread that stops by itself (a bounded
accept loop with a deadline), so no test can leave a listener behind.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from batch_stages import grid_plan

from texprep.batch import run_batch
from texprep.batch.dask_handshake import CONNECT_TIMEOUT_S, check_address
from texprep.errors import InputError

LIFETIME_S = 20.0  # a server thread gives up after this long whatever happens
HTTP_REPLY = b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"


@contextmanager
def server(answer: Callable[[socket.socket], None] | None) -> Iterator[str]:
    """A loopback listener; ``answer(conn)`` serves each connection, None never accepts one.

    Never accepting is what a SIGSTOPped scheduler looks like: the kernel completes the TCP
    handshake from the listen backlog and nobody ever reads or writes.
    """
    lsock = socket.socket()
    lsock.bind(("127.0.0.1", 0))
    lsock.listen(8)
    stop = threading.Event()
    held: list[socket.socket] = []

    def loop() -> None:
        end = time.monotonic() + LIFETIME_S
        lsock.settimeout(0.1)
        while not stop.is_set() and time.monotonic() < end:
            if answer is None:
                time.sleep(0.05)
                continue
            try:
                conn, _ = lsock.accept()
            except TimeoutError:
                continue
            held.append(conn)  # kept open (silent servers) until the test ends
            try:
                answer(conn)
            except OSError:
                pass

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{lsock.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        lsock.close()


def silent(conn: socket.socket) -> None:
    """Accept and say nothing (a server waiting for the client to speak first: the dashboard)."""


def http(conn: socket.socket) -> None:
    conn.sendall(HTTP_REPLY)


def huge_frame(conn: socket.socket) -> None:
    conn.sendall((1 << 62).to_bytes(8, "little"))


def garbage_frame(conn: socket.socket) -> None:
    conn.sendall((24).to_bytes(8, "little") + b"\x01" * 24)


def _plan(tmp_path: Path, data_dir: Path):
    return grid_plan(tmp_path / "out", [data_dir / "models" / "sphere.ply"], ("box",))


@pytest.mark.parametrize(
    ("answer", "words"),
    [
        pytest.param(None, "did not answer within 5 s (it accepted the connection but sent no Dask handshake",
                     marks=pytest.mark.slow),  # each waits out the 5 s bound
        pytest.param(silent, "did not answer within 5 s (it accepted the connection but sent no Dask handshake",
                     marks=pytest.mark.slow),
        (http, "is not a Dask scheduler: it answered with an HTTP reply"),
        (huge_frame, f"is not a Dask scheduler: it answered with a first frame of {1 << 62} bytes"),
        (garbage_frame, "is not a Dask scheduler: its first message is not a Dask handshake"),
    ],
    ids=["stopped", "silent", "http", "2^62-frame", "garbage"],
)
def test_a_server_that_is_not_an_answering_scheduler_is_one_line_in_bounded_time(answer, words, data_dir, tmp_path):
    with server(answer) as address:
        t0 = time.monotonic()
        with pytest.raises(InputError) as info:
            run_batch(_plan(tmp_path, data_dir), executor="dask", scheduler=address)
        took = time.monotonic() - t0
    assert took < CONNECT_TIMEOUT_S + 2, took
    assert info.value.exit_code == 2 and "\n" not in str(info.value)
    assert str(info.value).startswith(f"the Dask scheduler {address} " if answer in (None, silent) else address)
    assert words in str(info.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("address", ["ucx://127.0.0.1:1", "ws://127.0.0.1:1", "inproc://x", "tcp://host/x:1",
                                     "tcp://127.0.0.1:99999"])
def test_unsupported_or_malformed_addresses_are_refused_before_connecting(address):
    with pytest.raises(InputError, match="is not a Dask scheduler address") as info:
        check_address(address)
    assert info.value.exit_code == 2


def test_a_bare_host_port_means_tcp():
    assert check_address("127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    assert check_address("tls://[::1]:8786") == "tls://[::1]:8786"


@pytest.mark.slow
@pytest.mark.parametrize(("answer", "scheme"), [(None, "tcp"), (http, "tcp"), (huge_frame, "tcp"), (None, "ucx")])
def test_the_cli_says_one_line_exit_2_and_writes_nothing(answer, scheme, tmp_path):
    recipe = tmp_path / "r.toml"
    recipe.write_text('template = "{model}.glb"\n[inputs]\nsample = ["torus"]\n[[stage]]\nuse = "load"\n[[stage]]\nuse = "uv.box"\n'
                      '[[stage]]\nuse = "export.glb"\n')
    with server(answer) as address:
        if scheme != "tcp":
            address = address.replace("tcp://", f"{scheme}://")
        t0 = time.monotonic()
        res = subprocess.run(
            [sys.executable, "-m", "texprep", "run", str(recipe), "-o", str(tmp_path / "out"),
             "--executor", "dask", "--scheduler", address],
            capture_output=True, text=True, timeout=120,
        )
        took = time.monotonic() - t0
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2, res.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and "internal" not in lines[0], res.stderr
    assert address in lines[0]
    assert took < CONNECT_TIMEOUT_S + 10, took  # the interpreter's start-up on top of the bound
    assert not (tmp_path / "out").exists()
