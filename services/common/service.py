"""Service base: bus session + worker threads + a FastAPI app on uvicorn.

Every service exposes
- ``GET /livez``   200 while the process runs;
- ``GET /readyz``  200 when its dependencies are up, else 503 with the reasons;
- ``GET /status``  JSON details (never secrets, never images);
- ``GET /metrics`` Prometheus text.
It also holds a Zenoh liveliness token ``eldercare/<site>/alive/<service>/<instance>`` and
publishes its status on ``eldercare/<site>/status/<service>/<instance>`` every few seconds.

Reliability (docs/RELIABILITY.md): every worker and bus dispatcher is a supervised thread
(:mod:`.workers`): one that dies is restarted, and while any is dead or stalled ``/readyz``
answers 503 naming it; ``/status`` lists every worker with its last heartbeat.  Every request
passes :class:`.httpguard.Guard` (Host allow-list, body cap, bearer token before the body).
A service that cannot start (a weak token, an unusable store) raises :class:`StartupError`:
one line on stderr naming what is wrong, exit status 2.
"""
from __future__ import annotations

import logging
import sys
import threading
import time
from contextlib import asynccontextmanager
from typing import Any, Iterable

import uvicorn
from fastapi import FastAPI, Response
from fastapi.responses import JSONResponse, PlainTextResponse
from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from . import buspolicy, keys, secrets
from .bus import Bus
from .config.site import BusConfig, Site
from .httpguard import Guard, site_hosts
from .messages import ServiceStatus
from .stopping import SERVICE_STOP_LIMIT_S, end_if_stop_hangs
from .workers import Supervisor, Worker, beat

log = logging.getLogger(__name__)


class StartupError(SystemExit):
    """The service cannot start; ``message`` says why and names the file or secret. Exit status 2."""

    def __init__(self, message: str):
        super().__init__(2)
        self.message = message

    def __str__(self) -> str:
        return self.message


def fail_start(message: str) -> "StartupError":
    """Print ``message`` (one line on stderr); return the StartupError to raise."""
    print(f"eldercare: cannot start: {message}", file=sys.stderr)
    return StartupError(message)


class _Collector:
    def __init__(self, service: "Service"):
        self.service = service

    def describe(self):
        # Families are only read at scrape time: without this, registering would call collect()
        # from Service.__init__, before a subclass has set the fields its metrics read.
        return []

    def collect(self):
        yield from self.service._base_metrics()
        yield from self.service.metric_families()


class Service:
    """Subclass and override the hooks: ``on_bus_open``, ``start_workers``, ``stop_workers``,
    ``readiness``, ``details``, ``metric_families``, ``add_routes``."""

    name = "service"
    status_period_s = 2.0
    tokens: tuple[str, ...] = ()  # bearer-token secrets this service uses: refused at start when weak

    def __init__(self, site: Site, instance: str, host: str, port: int, bus_cfg: BusConfig | None = None):
        keys.chunk(instance, "instance")
        self.site = site
        self.instance = instance
        self.host = host
        self.port = port
        rel = site.reliability
        for name in self.tokens:
            problem = secrets.token_problem(name, rel.http.min_token_chars)
            if problem:
                raise fail_start(problem)
        self.supervisor = Supervisor(rel.supervision.stall_s, rel.supervision.restart_delay_s)
        bus_cfg = buspolicy.own_session(bus_cfg or site.bus, self.name, instance, site._base_dir)
        self.bus = Bus(bus_cfg, f"{self.name}/{instance}", limits=rel.messages, supervisor=self.supervisor)
        self._hosts = site_hosts(site) | ({host.lower()} if host else set())
        self.started = time.time()
        self.stopping = threading.Event()
        self.registry = CollectorRegistry(auto_describe=True)
        self.registry.register(_Collector(self))
        self._seq = 0
        self.app = self._make_app()

    # ----------------------------------------------------------------- hooks
    def on_bus_open(self) -> None:
        """Declare subscriptions here (called once the session is open)."""

    def start_workers(self) -> None:
        """Start worker threads with :meth:`spawn`."""

    def stop_workers(self) -> None:
        """Release resources; :attr:`stopping` is already set."""

    def readiness(self) -> list[str]:
        """Reasons (beyond the bus) why the service is not ready."""
        return []

    def details(self) -> dict[str, Any]:
        """Service-specific part of ``/status``."""
        return {}

    def readyz_details(self) -> dict[str, Any]:
        """Extra keys of the ``/readyz`` answer (e.g. a note that the service runs in dry-run)."""
        return {}

    def metric_families(self) -> Iterable:
        """Extra Prometheus metric families."""
        return ()

    def add_routes(self, app: FastAPI) -> None:
        """Add the service's own REST endpoints."""

    def protected(self, scope: dict) -> bool:
        """Whether a request (its ASGI scope) needs the bearer token (checked before its body is read)."""
        return False

    def bearer_token(self) -> str | None:
        """The API token, or None when none can be used (not configured, or its file unreadable: readiness says which)."""
        if "api_token" not in self.tokens:
            return None
        try:
            return secrets.secret("api_token")
        except secrets.SecretError:
            return None

    # --------------------------------------------------------------- helpers
    def spawn(self, target, name: str, *, heartbeat: bool = False, stall_s: float | None = None) -> Worker:
        """Start a supervised worker thread.  ``heartbeat=True``: a loop that calls :func:`beat`
        (``self.beat()``) at least every ``stall_s`` (default ``reliability.supervision.stall_s``)."""
        return self.supervisor.spawn(target, name, heartbeat=heartbeat, stall_s=stall_s)

    @staticmethod
    def beat() -> None:
        beat()

    def next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def reasons(self) -> list[str]:
        out = []
        bus_reason = self.bus.readiness()
        if bus_reason:
            out.append(bus_reason)
        out.extend(self.supervisor.reasons())
        for name in self.tokens:
            problem = secrets.token_problem(name, self.site.reliability.http.min_token_chars)
            if problem:
                out.append(problem)
        out.extend(self.readiness())
        return out

    def status(self) -> dict[str, Any]:
        reasons = self.reasons()
        return {
            "service": self.name,
            "instance": self.instance,
            "site": self.site.site,
            "ready": not reasons,
            "reasons": reasons,
            "uptime_s": round(time.time() - self.started, 1),
            "bus": self.bus.stats(),
            "workers": self.supervisor.stats(),
            "http_refused": dict(self.guard.refused) if self.guard else {},
            **self.details(),
        }

    def _base_metrics(self):
        labels = ["service", "instance"]
        values = [self.name, self.instance]
        g = GaugeMetricFamily("eldercare_ready", "1 when the service is ready", labels=labels)
        g.add_metric(values, 0.0 if self.reasons() else 1.0)
        yield g
        g = GaugeMetricFamily("eldercare_bus_connected", "1 when the Zenoh session reaches its router/peers", labels=labels)
        g.add_metric(values, 1.0 if self.bus.connected() else 0.0)
        yield g
        c = CounterMetricFamily("eldercare_bus_published", "Messages published", labels=labels)
        c.add_metric(values, self.bus.published_total)
        yield c
        c = CounterMetricFamily("eldercare_bus_rejected", "Received messages rejected as malformed or of an unknown version", labels=labels)
        c.add_metric(values, self.bus.rejected_total)
        yield c
        g = GaugeMetricFamily("eldercare_uptime_seconds", "Seconds since the service started", labels=labels)
        g.add_metric(values, time.time() - self.started)
        yield g

    def _on_open(self) -> None:
        if not self.bus.wait_open():
            return
        try:
            self.bus.liveliness_token(keys.alive(self.site.site, self.name, self.instance))
        except Exception:
            log.exception("%s: cannot declare the liveliness token", self.name)
        self.on_bus_open()

    def _publish_status(self) -> None:
        key = keys.status(self.site.site, self.name, self.instance)
        next_at = time.monotonic() + self.status_period_s
        while not self.stopping.wait(min(self.status_period_s, 1.0, max(0.01, next_at - time.monotonic()))):
            beat()
            if time.monotonic() < next_at:
                continue
            next_at = time.monotonic() + self.status_period_s
            if not self.bus.is_open:
                continue
            st = self.status()
            msg = ServiceStatus(service=self.name, instance=self.instance, ready=st["ready"], reasons=st["reasons"],
                                details={k: v for k, v in st.items() if k not in ("service", "instance", "ready", "reasons", "bus")},
                                seq=self.next_seq(), src=f"{self.name}/{self.instance}")
            self.bus.publish(key, msg, drop=True)

    # ------------------------------------------------------------- lifecycle
    def start(self) -> None:
        self.bus.open_in_background()
        self.spawn(self._on_open, "bus-ready")
        self.spawn(self._publish_status, "status", heartbeat=True)
        self.start_workers()

    def stop(self) -> None:
        self.stopping.set()
        self.supervisor.stop()
        try:
            self.stop_workers()
        finally:
            self.bus.close()

    def _make_app(self) -> FastAPI:
        @asynccontextmanager
        async def lifespan(app: FastAPI):
            self.start()
            try:
                yield
            finally:
                self.stop()

        app = FastAPI(title=f"eldercare {self.name}", version="1", lifespan=lifespan,
                      description=f"eldercare {self.name} service ({self.instance}).")

        @app.get("/livez", tags=["health"], summary="The process is alive")
        def livez():
            return {"alive": True}

        @app.get("/readyz", tags=["health"], summary="200 when dependencies are up, 503 with the reasons otherwise")
        def readyz():
            reasons = self.reasons()
            return JSONResponse({**self.readyz_details(), "ready": not reasons, "reasons": reasons}, status_code=200 if not reasons else 503)

        @app.get("/status", tags=["health"], summary="Details of this instance")
        def status():
            return self.status()

        @app.get("/metrics", tags=["health"], summary="Prometheus metrics", response_class=PlainTextResponse)
        def metrics():
            return Response(generate_latest(self.registry), media_type="text/plain; version=0.0.4; charset=utf-8")

        self.add_routes(app)
        self.guard: Guard | None = None

        def guarded(asgi):
            self.guard = Guard(asgi, allowed_hosts=lambda: self._hosts, max_body=lambda: self.site.reliability.http.max_body_bytes,
                               protected=self.protected, token=self.bearer_token)
            return self.guard
        app.add_middleware(_GuardFactory, make=guarded)
        return app

    def serve(self, stop_limit_s: int = SERVICE_STOP_LIMIT_S) -> None:
        """Run until SIGINT/SIGTERM (uvicorn handles the signals and runs the lifespan); a stop that has not
        ended the process ``stop_limit_s`` after the signal ends it (``services.common.stopping``)."""
        config = uvicorn.Config(self.app, host=self.host, port=self.port, log_level="warning", access_log=False)
        StopLimitedServer(config, stop_limit_s).run()


class StopLimitedServer(uvicorn.Server):
    """uvicorn's server, which on its first stop signal arms the end of a stop that hangs, and, when it ends
    otherwise (its port taken: uvicorn exits after the lifespan opened the bus), the end of an exit that hangs."""

    def __init__(self, config: uvicorn.Config, stop_limit_s: int):
        super().__init__(config)
        self.stop_limit_s = stop_limit_s
        self.armed = False

    def handle_exit(self, sig, frame) -> None:
        if not self.armed:
            self.armed = end_if_stop_hangs(self.stop_limit_s)
        super().handle_exit(sig, frame)

    def run(self, sockets=None) -> None:
        try:
            super().run(sockets)
        finally:
            if not self.armed:
                self.armed = end_if_stop_hangs(self.stop_limit_s)


class _GuardFactory:
    """Starlette builds its middleware stack lazily; this hands the built Guard back to the service."""

    def __init__(self, app, make):
        self.inner = make(app)

    async def __call__(self, scope, receive, send):
        await self.inner(scope, receive, send)
