"""Supervised threads: every worker and bus dispatcher of a service, restarted when it dies.

A :class:`Worker` runs one target in a daemon thread.  If the target raises (anything, even
``SystemExit`` injected into the thread), the worker is *dead*: counted, logged with the
traceback, and restarted by the :class:`Supervisor` after a back-off (``restart_delay_s``,
doubled per death in a row, at most 30 s).  A worker started with ``heartbeat=True`` is a loop
that calls :func:`beat` at least every few seconds; one whose last beat is older than its
``stall_s`` is *stalled*, and one that returns while the service is not stopping is dead too.
Until a dead or stalled worker runs again, :meth:`Supervisor.reasons` says so (the service's
``/readyz`` answers 503 with those reasons) and ``/status`` lists every worker with its last beat.
"""
from __future__ import annotations

import logging
import threading
import time
import traceback
from typing import Any, Callable

log = logging.getLogger(__name__)
_current = threading.local()
MAX_BACKOFF_S = 30.0


def beat() -> None:
    """Heartbeat of the worker running in this thread (no-op outside a worker)."""
    w = getattr(_current, "worker", None)
    if w is not None:
        w.beat_at = time.monotonic()


class Worker:
    def __init__(self, name: str, target: Callable[[], None], *, heartbeat: bool = False, stall_s: float | None = None):
        self.name, self.target = name, target
        self.heartbeat, self.stall_s = heartbeat, stall_s
        self.thread: threading.Thread | None = None
        self.beat_at = time.monotonic()
        self.started_at = self.beat_at
        self.runs = 0
        self.deaths = 0
        self.in_a_row = 0  # deaths since it last ran a while
        self.died_at: float | None = None
        self.last_error: str | None = None
        self.finished = False
        self.stopped = False  # retired on purpose (a closed subscription): never restarted

    def start(self) -> None:
        self.died_at, self.finished = None, False
        self.beat_at = self.started_at = time.monotonic()
        self.runs += 1
        self.thread = threading.Thread(target=self._main, name=self.name, daemon=True)
        self.thread.start()

    def _main(self) -> None:
        _current.worker = self
        try:
            self.target()
        except BaseException as exc:  # noqa: BLE001 - a thread that dies is recorded, whatever killed it
            self._died(f"{type(exc).__name__}: {exc}", traceback.format_exc())
            return
        if self.heartbeat and not self.stopped:
            self._died("returned", None, expected=True)
        else:
            self.finished = True

    def _died(self, error: str, tb: str | None, expected: bool = False) -> None:
        self.deaths += 1
        self.in_a_row = self.in_a_row + 1 if time.monotonic() - self.started_at < 60.0 else 1
        self.last_error = error[:300]
        self.died_at = time.monotonic()
        if not expected:
            log.error("worker %s died (%s); it is restarted\n%s", self.name, self.last_error, tb or "")

    def join(self, timeout: float | None = None) -> None:
        if self.thread is not None:
            self.thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self.thread is not None and self.thread.is_alive()

    def problem(self, now: float, default_stall_s: float) -> str | None:
        if self.stopped or self.finished:
            return None
        if not self.alive:
            if self.thread is None:
                return None  # not started yet
            since = now - (self.died_at or now)
            return f"worker {self.name} is dead since {since:.1f} s ({self.last_error}); restarts so far: {self.deaths}"
        stall = self.stall_s or default_stall_s
        if self.heartbeat and now - self.beat_at > stall:
            return f"worker {self.name} is stalled: last heartbeat {now - self.beat_at:.1f} s ago (limit {stall:g} s)"
        return None

    def stats(self, now: float) -> dict[str, Any]:
        state = "finished" if self.finished else "stopped" if self.stopped else "alive" if self.alive else "dead"
        return {"state": state, "last_beat_s": round(now - self.beat_at, 2) if self.heartbeat else None,
                "restarts": max(0, self.runs - 1), "deaths": self.deaths, "last_error": self.last_error}


class Supervisor:
    """Starts workers, restarts dead ones, and tells which are dead or stalled."""

    def __init__(self, stall_s: float = 5.0, restart_delay_s: float = 1.0, period_s: float = 0.2):
        self.stall_s, self.restart_delay_s, self.period_s = stall_s, restart_delay_s, period_s
        self.workers: list[Worker] = []
        self.stopping = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def spawn(self, target: Callable[[], None], name: str, *, heartbeat: bool = False, stall_s: float | None = None) -> Worker:
        w = Worker(name, target, heartbeat=heartbeat, stall_s=stall_s)
        with self._lock:
            self.workers.append(w)
        w.start()
        self._ensure_running()
        return w

    def _ensure_running(self) -> None:
        with self._lock:
            if self._thread is None and not self.stopping.is_set():
                self._thread = threading.Thread(target=self._run, name="supervisor", daemon=True)
                self._thread.start()

    def _run(self) -> None:
        while not self.stopping.wait(self.period_s):
            try:
                self.check()
            except Exception:  # noqa: BLE001 - the supervisor itself must not die
                log.exception("supervisor: check failed")

    def check(self) -> None:
        now = time.monotonic()
        with self._lock:
            self.workers = [w for w in self.workers if not (w.finished and w.thread is not None and not w.alive)]  # done: forget
            workers = list(self.workers)
        for w in workers:
            if w.stopped or w.finished or w.alive or w.thread is None or self.stopping.is_set():
                continue
            delay = min(MAX_BACKOFF_S, self.restart_delay_s * 2 ** max(0, w.in_a_row - 1))
            if now - (w.died_at or now) >= delay:
                log.warning("worker %s: restarting it (death %d: %s)", w.name, w.deaths, w.last_error)
                w.start()

    def reasons(self) -> list[str]:
        now = time.monotonic()
        with self._lock:
            workers = list(self.workers)
        return [p for p in (w.problem(now, self.stall_s) for w in workers) if p]

    def stats(self) -> dict[str, Any]:
        now = time.monotonic()
        with self._lock:
            workers = list(self.workers)
        return {w.name: w.stats(now) for w in workers}

    def stop(self) -> None:
        self.stopping.set()
