"""Preparations off the request threads: one job per cache key, shared by every request for it.

Two daemon workers: one for the CPU stages (assets), one that owns the GL context (the
environment's prefilter, the screen-space figures): moderngl's EGL context belongs to the
thread that made it. Daemon threads, so a stop (SIGINT/SIGTERM) never waits on a long job.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

from texprep.errors import one_line


class Worker:
    """One daemon thread running submitted calls in order."""

    def __init__(self, name: str) -> None:
        self._q: queue.Queue = queue.Queue()
        threading.Thread(target=self._loop, name=name, daemon=True).start()

    def _loop(self) -> None:
        while True:
            fn, fut = self._q.get()
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn())
            except BaseException as exc:  # the page shows it; the worker goes on
                fut.set_exception(exc)

    def submit(self, fn: Callable[[], Any]) -> Future:
        fut: Future = Future()
        self._q.put((fn, fut))
        return fut


@dataclass
class Job:
    key: str
    future: Future
    progress: list[str] = field(default_factory=lambda: ["queued"])

    def state(self) -> dict[str, Any]:
        if not self.future.done():
            return {"state": "running", "progress": self.progress[-1]}
        exc = self.future.exception()
        if exc is not None:
            return {"state": "error", "error": one_line(exc)}
        return {"state": "ready", "result": self.future.result()}



def _retry(job: Job) -> bool:
    """A job that failed on something other than its input (a full disk, a killed child) runs
    again when asked for; bad input fails the same way every time (the key is its content)."""
    from texprep.errors import InputError

    if not job.future.done():
        return False
    exc = job.future.exception()
    return exc is not None and not isinstance(exc, InputError)


class Jobs:
    """key -> Job; ``start`` returns the running job of a key instead of starting a second."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._jobs: dict[str, Job] = {}
        self.cpu = Worker("texprep-view-prepare")
        self.gl = Worker("texprep-view-gl")

    def start(self, key: str, fn: Callable[[Callable[[str], None]], Any], gl: bool = False) -> Job:
        with self._lock:
            job = self._jobs.get(key)
            if job is not None and not _retry(job):
                return job
            progress = ["queued"]
            fut = (self.gl if gl else self.cpu).submit(lambda: fn(progress.append))
            job = Job(key, fut, progress)
            self._jobs[key] = job
            return job

    def wait(self, job: Job, timeout: float) -> dict[str, Any]:
        try:
            job.future.exception(timeout=timeout)
        except TimeoutError:
            pass
        return job.state()
