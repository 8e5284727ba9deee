"""texprep view's server: only its own files, only GET/HEAD, no listings, a clean stop."""

from __future__ import annotations

import http.client
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from texprep.view import catalog
from texprep.view.server import make_server, serve, url_of

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("viewcache")
    (root / "assets" / "abc").mkdir(parents=True)
    (root / "assets" / "abc" / "scene.json").write_text("{}")
    secret = tmp_path_factory.mktemp("outside") / "secret.txt"
    secret.write_text("user data")
    (root / "assets" / "abc" / "link.txt").symlink_to(secret)
    (root / "assets" / "dirlink").symlink_to(secret.parent, target_is_directory=True)
    srv = make_server(catalog.build(), cache_root=root)
    stop = threading.Event()
    t = threading.Thread(target=serve, args=(srv, stop), daemon=True)
    t.start()
    yield srv, secret
    stop.set()
    t.join(5)


def _get(srv, path: str, method: str = "GET") -> tuple[int, bytes]:
    host, port = srv.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=30)
    conn.putrequest(method, path, skip_accept_encoding=True)  # putrequest: the raw path, unnormalised
    conn.endheaders()
    r = conn.getresponse()
    body = r.read()
    conn.close()
    return r.status, body


def test_binds_loopback_on_a_free_port(server):
    srv, _ = server
    assert srv.server_address[0] == "127.0.0.1" and srv.server_address[1] > 0
    assert url_of(srv).startswith("http://127.0.0.1:")


def test_serves_the_page_its_static_files_shaders_and_cache(server):
    srv, _ = server
    for path in ("/", "/static/view.js", "/static/render.js", "/shaders/shade.frag.glsl", "/shaders/common.glsl",
                 "/cache/assets/abc/scene.json", "/api/catalog"):
        status, body = _get(srv, path)
        assert status == 200 and body, path
    assert b'<canvas id="view"' in _get(srv, "/")[1]
    # the GLSL served is the file the headless renderer compiles
    assert _get(srv, "/shaders/shade.frag.glsl")[1] == (REPO / "shaders" / "shade.frag.glsl").read_bytes()


@pytest.mark.parametrize("path", [
    "/../pyproject.toml", "/static/../server.py", "/static/%2e%2e/server.py", "/static/%2E%2E/%2E%2E/cli/app.py",
    "/shaders/%2e%2e/pyproject.toml", "/cache/assets/../../../etc/passwd", "/cache/assets/%2e%2e/%2e%2e/etc/passwd",
    "//etc/passwd", "/static//etc/passwd", "/static/%2Fetc%2Fpasswd", "/cache/%2Fetc/passwd", "/etc/passwd",
    "/cache/assets/abc/link.txt", "/cache/assets/dirlink/secret.txt", "/static/..%5c..%5cpyproject.toml",
    "/cache/ibl/x", "/shaders/../texprep/__init__.py", "/static/./view.js", "/static/view.js%00.png",
])
def test_paths_outside_its_files_are_404(server, path):
    srv, secret = server
    status, body = _get(srv, path)
    assert status == 404, (path, status)
    assert b"user data" not in body and b"root:" not in body


@pytest.mark.parametrize("path", ["/static/", "/static", "/cache/assets/abc/", "/cache/assets/", "/shaders/"])
def test_no_directory_listings(server, path):
    status, body = _get(server[0], path)
    assert status == 404 and b"scene.json" not in body and b"view.js" not in body


@pytest.mark.parametrize("method", ["POST", "PUT", "DELETE", "PATCH", "OPTIONS"])
def test_only_get_and_head(server, method):
    assert _get(server[0], "/", method)[0] == 405
    status, body = _get(server[0], "/", "HEAD")
    assert status == 200 and body == b""


def test_unknown_model_is_one_line_json_error(server):
    status, body = _get(server[0], "/api/asset?model=nope&method=spherical")
    assert status == 400 and b"unknown model" in body


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_stops_cleanly_on_signal(tmp_path, sig):
    env = dict(os.environ, TEXPREP_VIEW_CACHE=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "texprep", "view"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert line.startswith("view: http://127.0.0.1:"), line
        port = int(line.strip().rsplit(":", 1)[1].rstrip("/"))
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        # an xatlas preparation under way: its isolated native child must go with the server
        conn.request("GET", "/api/asset?model=bust&pack=tiles&method=xatlas")
        assert conn.getresponse().status == 200
        deadline, kids = time.monotonic() + 15, []
        while not kids and time.monotonic() < deadline:
            kids = _children(proc.pid)
            time.sleep(0.05)
        assert kids, "the xatlas child never started"
        proc.send_signal(sig)
        assert proc.wait(timeout=20) == 130
        assert proc.stderr.read().strip() == ""  # no traceback
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.5)
    alive = [k for k in kids if Path(f"/proc/{k}").exists() and "Z" not in (Path(f"/proc/{k}/stat").read_text().rsplit(")", 1)[1].split()[:1])]
    assert alive == []
    with pytest.raises(OSError):
        socket_probe = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
        socket_probe.request("GET", "/")
        socket_probe.getresponse()


@pytest.mark.slow
def test_a_missing_model_or_a_busy_port_is_one_line_exit_2(tmp_path, server):
    env = dict(os.environ, TEXPREP_VIEW_CACHE=str(tmp_path / "cache"))
    missing = subprocess.run([sys.executable, "-m", "texprep", "view", str(tmp_path / "nope.obj")],
                             capture_output=True, text=True, env=env, timeout=60)
    busy = subprocess.run([sys.executable, "-m", "texprep", "view", "--port", str(server[0].server_address[1])],
                          capture_output=True, text=True, env=env, timeout=60)
    for res, word in ((missing, "nope.obj"), (busy, "cannot listen")):
        assert res.returncode == 2 and word in res.stderr + res.stdout
        assert len((res.stderr + res.stdout).strip().splitlines()) == 1 and "Traceback" not in res.stderr
