"""Service base: bus session + worker threads + a FastAPI app on uvicorn.

Every service exposes
- ``GET /livez``   200 while the process runs;
- ``GET /readyz``  200 when its dependencies are up, else 503 with the reasons;
- ``GET /status``  JSON details (never secrets, never images);
- ``GET /metrics`` Prometheus text.
It also holds a Zenoh liveliness token ``eldercare/<site>/alive/<service>/<instance>`` and
publishes its status on ``eldercare/<site>/status/<service>/<instance>`` every few seconds.
"""
from __future__ import annotations

import logging
import threading
import time
from contextlib import asynccontextmanager
from typing import Any, Iterable

import uvicorn
from fastapi import FastAPI, Response
from fastapi.responses import JSONResponse, PlainTextResponse
from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from . import keys
from .bus import Bus
from .config.site import BusConfig, Site
from .messages import ServiceStatus

log = logging.getLogger(__name__)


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

    def __init__(self, site: Site, instance: str, host: str, port: int, bus_cfg: BusConfig | None = None):
        keys.chunk(instance, "instance")
        self.site = site
        self.instance = instance
        self.host = host
        self.port = port
        self.bus = Bus(bus_cfg or site.bus, f"{self.name}/{instance}")
        self.started = time.time()
        self.stopping = threading.Event()
        self.registry = CollectorRegistry(auto_describe=True)
        self.registry.register(_Collector(self))
        self._seq = 0
        self._threads: list[threading.Thread] = []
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

    # --------------------------------------------------------------- helpers
    def spawn(self, target, name: str) -> threading.Thread:
        t = threading.Thread(target=self._guard(target, name), name=name, daemon=True)
        self._threads.append(t)
        t.start()
        return t

    def _guard(self, target, name):
        def run():
            while not self.stopping.is_set():
                try:
                    target()
                    return
                except Exception:
                    log.exception("%s: worker %s crashed; restarting it in 1 s", self.name, name)
                    self.stopping.wait(1.0)
        return run

    def next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def reasons(self) -> list[str]:
        out = []
        bus_reason = self.bus.readiness()
        if bus_reason:
            out.append(bus_reason)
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
        while not self.stopping.wait(self.status_period_s):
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
        self.spawn(self._publish_status, "status")
        self.start_workers()

    def stop(self) -> None:
        self.stopping.set()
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
        return app

    def serve(self) -> None:
        """Run until SIGINT/SIGTERM (uvicorn handles the signals and runs the lifespan)."""
        config = uvicorn.Config(self.app, host=self.host, port=self.port, log_level="warning", access_log=False)
        uvicorn.Server(config).run()
