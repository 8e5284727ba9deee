"""Run the viewer until SIGINT/SIGTERM: print the URL, serve, stop cleanly (exit 130)."""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path

STOPPED = 130  # as a shell reports a process ended by Ctrl-C


def run(models: list[Path], packs: list[Path], envs: list[Path], methods: list[str], *, host: str = "127.0.0.1",
        port: int = 0, open_browser: bool = False, cache: Path | None = None) -> int:
    from texprep.view import catalog
    from texprep.view.server import make_server, serve, url_of

    cat = catalog.build(models, packs, envs, methods)
    server = make_server(cat, host, port, cache)
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        url = url_of(server)
        print(f"view: {url}", flush=True)
        if open_browser:
            import webbrowser

            webbrowser.open(url)
        serve(server, stop)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    sys.stdout.flush()
    return STOPPED
