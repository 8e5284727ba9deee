"""The page's server: stdlib ThreadingHTTPServer on loopback, GET/HEAD only, its own files only.

Served: the package's static files (/, /static/...), the GLSL of shaders/ (/shaders/...),
the asset cache's entries (/cache/assets/..., /cache/envs/...) and a small JSON API (/api/...).
Any other path, a `..` or `.` segment (also percent-encoded), a folder, or a file whose real
path leaves its root (a symlink out) is 404; there are no directory listings (docs/view.md).
"""

from __future__ import annotations

import importlib.resources
import json
import mimetypes
import os
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

from texprep.errors import InputError, one_line
from texprep.view.catalog import Catalog
from texprep.view.jobs import Jobs

TYPES = {".js": "text/javascript", ".glsl": "text/plain", ".bin": "application/octet-stream",
         ".f32": "application/octet-stream", ".glb": "model/gltf-binary", ".json": "application/json"}
CACHE_KINDS = ("assets", "envs")


def package_dir(name: str) -> Path:
    return Path(os.fspath(importlib.resources.files("texprep").joinpath(name)))


def safe_file(root: Path, parts: list[str]) -> Path | None:
    """root/parts if it is a regular file whose real path lies inside root's, else None."""
    if not parts or any(p in ("", ".", "..") or "\\" in p or "\0" in p for p in parts):
        return None
    real_root = os.path.realpath(root)
    real = os.path.realpath(os.path.join(real_root, *parts))
    if os.path.commonpath([real_root, real]) != real_root or not os.path.isfile(real):
        return None
    return Path(real)


def default_cache_root() -> Path:
    """$TEXPREP_VIEW_CACHE, else $XDG_CACHE_HOME/texprep/view (else ~/.cache/texprep/view)."""
    if os.environ.get("TEXPREP_VIEW_CACHE"):
        return Path(os.environ["TEXPREP_VIEW_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "texprep" / "view"


class App:
    """What the handler serves: the catalog, the cache root and the jobs preparing entries."""

    def __init__(self, catalog: Catalog, cache_root: Path) -> None:
        self.catalog = catalog
        self.root = Path(cache_root)
        self.jobs = Jobs()
        self.static = package_dir("view/static")
        self.shaders = package_dir("shaders")
        self._loaded: dict[str, Any] = {}  # asset folder -> Asset (screen figures; GL thread only)

    # --- the API ---------------------------------------------------------------------------

    def _pick(self, q: dict[str, str], name: str, table: dict, allow_none: bool = False):
        value = q.get(name, "")
        if allow_none and value in ("", "none"):
            return None
        if value not in table:
            raise InputError(f"unknown {name} {value!r}; choose from {', '.join(table) or 'none'}")
        return table[value]

    def asset_job(self, q: dict[str, str]):
        from texprep.view import prepare

        model = self._pick(q, "model", self.catalog.models)
        pack = self._pick(q, "pack", self.catalog.packs, allow_none=True)
        method = q.get("method") or self.catalog.default_method(model)
        prepare.check_method(method, self.catalog.methods)
        key = "asset:" + prepare.asset_key(model, pack, method)

        def run(say):
            folder = prepare.prepare_asset(model, pack, method, self.root, say)
            return {"url": f"/cache/assets/{folder.name}/", "folder": str(folder), "doc": "scene.json"}

        return self.jobs.start(key, run)

    def env_job(self, q: dict[str, str]):
        from texprep.view import prepare

        env = self._pick(q, "env", self.catalog.envs)

        def run(say):
            folder = prepare.prepare_env(env, self.root, say)
            return {"url": f"/cache/envs/{folder.name}/", "folder": str(folder), "doc": "env.json"}

        return self.jobs.start("env:" + prepare.env_key(env), run, gl=True)

    def screen(self, q: dict[str, str]) -> dict[str, Any]:
        """The screen-space figures of the frame (texprep.render.job.screen_figures), on the GL thread."""
        from texprep.render.camera import Camera
        from texprep.render.job import screen_figures

        job = self.asset_job(q)
        state = self.jobs.wait(job, 600)
        if state["state"] != "ready":
            raise InputError(state.get("error", "the asset is not ready"))
        folder = Path(state["result"]["folder"])

        def num(name, default=None):
            v = q.get(name)
            try:
                return default if v in (None, "") else float(v)
            except ValueError:
                raise InputError(f"{name} must be a number, got {v!r}") from None

        camera = Camera(num("azimuth", 45.0), num("elevation", 25.0), num("distance"), num("fov", 35.0))
        size = int(num("size", 512))

        def run():
            from texprep.view.prepare import load_for_render

            hit = self._loaded.get(str(folder))
            if hit is None:
                import tempfile

                work = tempfile.TemporaryDirectory(prefix="texprep-view-")  # the maps, removed with the entry
                hit = (load_for_render(folder / "asset.glb", Path(work.name)), work)
                if len(self._loaded) > 8:
                    self._loaded.clear()
                self._loaded[str(folder)] = hit
            return screen_figures(hit[0], camera, size)

        return self.jobs.gl.submit(run).result(timeout=600)


def _query(url: str) -> dict[str, str]:
    return {k: v[-1] for k, v in parse_qs(urlsplit(url).query).items()}


class Handler(BaseHTTPRequestHandler):
    server_version = "texprep-view"
    app: App  # set on the subclass made by make_server

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002  (the stdlib's name)
        pass  # quiet: the command prints its URL and nothing per request

    def _send(self, status: int, body: bytes, ctype: str, head: bool = False) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        if not head:
            self.wfile.write(body)

    def _json(self, status: int, doc: Any, head: bool = False) -> None:
        self._send(status, json.dumps(doc).encode(), "application/json", head)

    def _not_found(self, head: bool) -> None:
        self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain", head)

    def _file(self, path: Path | None, head: bool) -> None:
        if path is None:
            return self._not_found(head)
        try:
            data = path.read_bytes()
        except OSError:
            return self._not_found(head)
        ctype = TYPES.get(path.suffix.lower()) or mimetypes.guess_type(path.name)[0] or "application/octet-stream"
        self._send(HTTPStatus.OK, data, ctype, head)

    def _route(self, head: bool) -> None:
        raw = urlsplit(self.path).path
        parts = [unquote(p) for p in raw.split("/")[1:]]
        if any("/" in p for p in parts):  # an encoded slash is never part of a name
            return self._not_found(head)
        app = self.app
        if parts in ([""], ["index.html"]):
            return self._file(safe_file(app.static, ["index.html"]), head)
        top, rest = parts[0], parts[1:]
        if top == "static":
            return self._file(safe_file(app.static, rest), head)
        if top == "shaders":
            return self._file(safe_file(app.shaders, rest) if rest and rest[-1].endswith(".glsl") else None, head)
        if top == "cache":
            ok = len(rest) >= 2 and rest[0] in CACHE_KINDS
            return self._file(safe_file(app.root / rest[0], rest[1:]) if ok else None, head)
        if top == "api" and len(rest) == 1:
            return self._api(rest[0], _query(self.path), head)
        return self._not_found(head)

    def _api(self, name: str, q: dict[str, str], head: bool) -> None:
        try:
            if name == "catalog":
                return self._json(200, self.app.catalog.to_json(), head)
            if name in ("asset", "env"):
                job = (self.app.asset_job if name == "asset" else self.app.env_job)(q)
                wait = min(float(q.get("wait", 0) or 0), 30.0)
                state = self.app.jobs.wait(job, wait) if wait > 0 else job.state()
                return self._json(200, _public(state), head)
            if name == "screen":
                return self._json(200, {"state": "ready", "result": self.app.screen(q)}, head)
        except (InputError, ValueError, TimeoutError) as exc:
            return self._json(400, {"state": "error", "error": one_line(exc)}, head)
        return self._not_found(head)

    def do_GET(self) -> None:  # noqa: N802  (the stdlib's names)
        self._route(False)

    def do_HEAD(self) -> None:  # noqa: N802
        self._route(True)

    def _refuse(self) -> None:
        body = b"only GET and HEAD\n"
        self.send_response(HTTPStatus.METHOD_NOT_ALLOWED)
        self.send_header("Allow", "GET, HEAD")
        self.send_header("Content-Type", "text/plain")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    do_POST = do_PUT = do_DELETE = do_PATCH = do_OPTIONS = do_TRACE = do_CONNECT = _refuse  # noqa: N815


def _public(state: dict[str, Any]) -> dict[str, Any]:
    """A job's state without server-side paths; a ready entry's scene.json / env.json rides along
    (one round trip less before the page can fetch the buffers and compile its programs)."""
    if state.get("state") == "ready":
        result = state["result"]
        try:
            doc = json.loads((Path(result["folder"]) / result["doc"]).read_text())
        except (OSError, ValueError):
            doc = None
        return {"state": "ready", "url": result["url"], "doc": doc}
    return state


class Server(ThreadingHTTPServer):
    daemon_threads = True  # a slow request never holds the stop


def make_server(catalog: Catalog, host: str = "127.0.0.1", port: int = 0, cache_root: Path | None = None) -> Server:
    app = App(catalog, cache_root or default_cache_root())
    handler = type("BoundHandler", (Handler,), {"app": app})
    try:
        server = Server((host, port), handler)
    except OSError as exc:
        raise InputError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    server.app = app
    return server


def url_of(server: Server) -> str:
    host, port = server.server_address[:2]
    return f"http://{host}:{port}/"


def serve(server: Server, stop: threading.Event) -> None:
    """serve_forever on a thread until ``stop`` is set; then shut down and close the socket."""
    t = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.2}, daemon=True)
    t.start()
    try:
        while not stop.wait(0.5):
            pass
    finally:
        server.shutdown()
        server.server_close()
