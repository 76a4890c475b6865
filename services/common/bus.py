"""The bus: a thin layer over an eclipse-zenoh session.

- The session is opened from the site's ``bus`` config: client mode towards a router for
  deployment, peer mode on loopback for the embedded demo; multicast scouting is off unless
  asked.  In client mode the session keeps retrying the router forever and reconnects by
  itself when the router restarts; :meth:`Bus.connected` tells whether a router is there.
- Zenoh callbacks only put the raw sample on a bounded queue; one dispatcher thread per
  subscription decodes and calls the handler, so handlers may publish freely (never call
  Zenoh inside a Zenoh callback).
- Payloads are decoded with :mod:`services.common.messages` within the site's
  ``reliability.messages`` limits; bad payloads are counted per subscription and logged
  (rate-limited), never raised into the service (``decode`` raises nothing but DecodeError).
- A handler that raises is counted and logged; the dispatcher goes on with the next message.
  Dispatchers are supervised :class:`~services.common.workers.Worker` threads with a heartbeat:
  one that dies anyway is restarted, and one that is dead or stalled (a handler stuck for longer
  than ``stall_s``) makes the service not ready until it runs again.
"""
from __future__ import annotations

import json
import logging
import queue
import re
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

import zenoh

from . import buspolicy
from . import keys
from .config.reliability import MessageLimits
from .config.site import BusConfig
from .messages import DecodeError, Message, decode, encode
from .throttle import LogThrottle
from .workers import Supervisor, Worker, beat

log = logging.getLogger(__name__)

Handler = Callable[[str, Message], None]


def zenoh_config(cfg: BusConfig) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_scouting))
    creds = buspolicy.credentials(cfg)  # this service's own Zenoh user (docs/DEPLOY.md, Bus security)
    if creds:
        conf.insert_json5("transport/auth/usrpwd", json.dumps({"user": creds[0], "password": creds[1]}))
    if cfg.connect:
        conf.insert_json5("connect/endpoints", json.dumps(cfg.connect))
    if cfg.listen:
        conf.insert_json5("listen/endpoints", json.dumps(cfg.listen))
    if cfg.mode == "client":
        conf.insert_json5("connect/timeout_ms", "-1")  # wait for the router, never give up
    else:
        conf.insert_json5("connect/exit_on_failure", "false")  # a peer may start before its peers
    return conf


@dataclass
class SubscriptionStats:
    received: int = 0
    handled: int = 0
    rejected: Counter = field(default_factory=Counter)  # reason -> count
    overflow: int = 0
    handler_errors: int = 0


class _Subscription:
    def __init__(self, bus: "Bus", key: str, handler: Handler, expected: type[Message] | None, maxsize: int, latest_only: bool):
        self.bus, self.key, self.handler, self.expected = bus, key, handler, expected
        self.latest_only = latest_only
        self.queue: queue.Queue = queue.Queue(maxsize=maxsize)
        self.stats = SubscriptionStats()
        self.zsub = None
        self._bad_log = LogThrottle(5.0)  # a flood of bad messages or handler errors logs one line per 5 s
        self._error_log = LogThrottle(5.0)
        self.worker: Worker | None = None

    def on_sample(self, sample: zenoh.Sample) -> None:  # Zenoh's thread: enqueue only
        item = (str(sample.key_expr), sample.payload.to_bytes())
        self.stats.received += 1
        try:
            self.queue.put_nowait(item)
        except queue.Full:
            self.stats.overflow += 1
            if self.latest_only:  # drop the oldest, keep the newest
                try:
                    self.queue.get_nowait()
                    self.queue.put_nowait(item)
                except (queue.Empty, queue.Full):
                    pass

    def _run(self) -> None:
        while True:
            beat()
            try:
                item = self.queue.get(timeout=0.5)
            except queue.Empty:
                continue
            if item is None:
                return
            self.dispatch(*item)

    def dispatch(self, key: str, payload: bytes) -> None:
        """Decode one payload and hand it to the handler; nothing it does escapes."""
        try:
            msg = decode(payload, self.expected, self.bus.limits)
        except DecodeError as exc:
            reason = str(exc)
            self.stats.rejected[reason.split(":")[0][:60]] += 1
            self.bus.rejected_total += 1
            if self._bad_log.due():
                log.warning("dropped a bad message on %s: %s (rejected so far: %d)", key, reason, sum(self.stats.rejected.values()))
            return
        try:
            self.handler(key, msg)
            self.stats.handled += 1
        except Exception:  # a handler bug must not kill the subscription
            self.stats.handler_errors += 1
            if self._error_log.due() or self.stats.handler_errors <= 3:
                log.exception("handler for %s failed on a %s message (handler errors so far: %d)", key, msg.KIND, self.stats.handler_errors)

    def stop(self) -> None:
        if self.worker is not None:
            self.worker.stopped = True
        self.queue.put(None)


class Bus:
    """One Zenoh session of one service instance."""

    def __init__(self, cfg: BusConfig, name: str = "eldercare", *, limits: MessageLimits | None = None,
                 supervisor: Supervisor | None = None):
        self.cfg = cfg
        self.name = name
        self.limits = limits or MessageLimits()
        self._own_supervisor = supervisor is None
        self.supervisor = supervisor or Supervisor()
        self.session: zenoh.Session | None = None
        self._publishers: dict[tuple[str, bool], zenoh.Publisher] = {}
        self._subs: list[_Subscription] = []
        self._tokens: list = []
        self._lock = threading.Lock()
        self._opened = threading.Event()
        self._closed = False
        self.published_total = 0
        self.publish_errors = 0
        self.rejected_total = 0
        self.open_error: str | None = None
        self._open_since: float | None = None  # monotonic time the first try to open began
        self._diagnosis: tuple[float, str, bool] | None = None  # (monotonic time, why the session is not open, refused)

    # ---------------------------------------------------------------- session
    def open(self) -> "Bus":
        """Open the session (blocks until the router answers in client mode)."""
        if self._open_since is None:
            self._open_since = time.monotonic()
        try:
            session = zenoh.open(zenoh_config(self.cfg))
        except zenoh.ZError as exc:
            self.open_error = str(exc)
            raise
        with self._lock:
            if self._closed:
                session.close()
                return self
            self.session = session
            pending = list(self._subs)
        for sub in pending:
            self._declare(sub)
        self._opened.set()
        return self

    def open_in_background(self) -> threading.Thread:
        def run():
            while not self._closed:
                try:
                    self.open()
                    return
                except zenoh.ZError as exc:
                    log.warning("bus: cannot open the Zenoh session (%s); retrying", exc)
                    time.sleep(1.0)
        t = threading.Thread(target=run, name="bus-open", daemon=True)
        t.start()
        return t

    def wait_open(self, timeout: float | None = None) -> bool:
        return self._opened.wait(timeout)

    @property
    def is_open(self) -> bool:
        return self.session is not None and not self._closed

    def connected(self) -> bool:
        """Client mode: a router is connected.  Peer mode: the session is open."""
        s = self.session
        if s is None or self._closed:
            return False
        if self.cfg.mode == "client":
            try:
                return len(s.info.routers_zid()) > 0
            except zenoh.ZError:
                return False
        return True

    def readiness(self) -> str | None:
        """None when usable, else the reason it is not."""
        if self.session is None:
            where = ", ".join(self.cfg.connect) or "peers"
            why = self._why_not_open()
            return f"bus: connecting to {where}" + (f": {why}" if why else f" ({self.open_error})" if self.open_error else "")
        if not self.connected():
            return f"bus: no Zenoh router reachable at {', '.join(self.cfg.connect)}"
        if self._own_supervisor:
            dead = [r for r in self.supervisor.reasons() if r.startswith("worker bus-sub:")]
            if dead:
                return "bus: " + "; ".join(dead)
        return None

    def _why_not_open(self) -> str | None:
        """Client mode, trying for longer than ``refused_after_s``: does a router listen there at all?

        Zenoh says nothing to a client it refuses (a wrong user or password: the router closes the
        link, the client retries); a TCP probe of the endpoints tells that from a router that is
        down or unreachable. Probed at most every 2 s (readiness is asked by health checks)."""
        if self.cfg.mode != "client" or self._open_since is None or time.monotonic() - self._open_since < self.cfg.refused_after_s:
            return None
        now = time.monotonic()
        if self._diagnosis and now - self._diagnosis[0] < 2.0:
            return self._diagnosis[1]
        answering = [e for e in self.cfg.connect if _accepts_tcp(e)]
        if answering:
            why = (f"a router accepts connections at {', '.join(answering)} but has not let this session in for "
                   f"{now - self._open_since:.0f} s: refused? ({buspolicy.describe_credentials(self.cfg)})")
            if not (self._diagnosis and self._diagnosis[2]):  # logged once per refusal, not at every probe
                log.error("bus: %s", why)
        else:
            why = "no router answers there"
        self._diagnosis = (now, why, bool(answering))
        return why

    def close(self) -> None:
        with self._lock:
            self._closed = True
            subs = list(self._subs)
        for sub in subs:
            sub.stop()
        if self._own_supervisor:
            self.supervisor.stop()
        s, self.session = self.session, None
        if s is not None:
            try:
                s.close()
            except zenoh.ZError:
                pass

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -------------------------------------------------------------- publishing
    def publish(self, key: str, msg: Message | bytes, *, drop: bool = False) -> bool:
        """Publish a message.  ``drop=True``: DROP congestion control (stale data is worthless).

        Returns False (and counts it) when the session is not open or Zenoh refused it.
        """
        payload = msg if isinstance(msg, (bytes, bytearray)) else encode(msg)
        s = self.session
        if s is None:
            self.publish_errors += 1
            return False
        try:
            pub = self._publishers.get((key, drop))
            if pub is None:
                pub = s.declare_publisher(
                    key,
                    congestion_control=zenoh.CongestionControl.DROP if drop else zenoh.CongestionControl.BLOCK,
                    priority=zenoh.Priority.DATA if drop else zenoh.Priority.INTERACTIVE_HIGH,
                )
                self._publishers[(key, drop)] = pub
            pub.put(payload)
            self.published_total += 1
            return True
        except zenoh.ZError as exc:
            self.publish_errors += 1
            log.warning("bus: publish on %s failed: %s", key, exc)
            return False

    def has_subscribers(self, key: str) -> bool:
        """Whether anybody subscribes to ``key`` (True when unknown)."""
        pub = self._publishers.get((key, True)) or self._publishers.get((key, False))
        if pub is None:
            return True
        try:
            status = pub.matching_status
            return bool(getattr(status, "matching", status))
        except (zenoh.ZError, AttributeError):
            return True

    # ------------------------------------------------------------- subscribing
    def subscribe(self, key: str, handler: Handler, expected: type[Message] | None = None, *,
                  maxsize: int = 256, latest_only: bool = False) -> SubscriptionStats:
        """Call ``handler(key, message)`` on a dispatcher thread for each valid message on ``key``."""
        sub = _Subscription(self, key, handler, expected, maxsize, latest_only)
        sub.worker = self.supervisor.spawn(sub._run, f"bus-sub:{key}", heartbeat=True)
        with self._lock:
            self._subs.append(sub)
            ready = self.session is not None
        if ready:
            self._declare(sub)
        return sub.stats

    def _declare(self, sub: _Subscription) -> None:
        assert self.session is not None
        sub.zsub = self.session.declare_subscriber(sub.key, sub.on_sample)

    def follow_alive(self, site: str, service: str, alive: dict[str, bool]) -> None:
        """Keep ``alive[instance]`` up to date from the liveliness tokens of ``service`` (history included)."""
        if self.session is None:
            raise RuntimeError("bus is not open")

        def on_sample(sample: zenoh.Sample) -> None:  # Zenoh's thread: a dict update only
            p = keys.parts(str(sample.key_expr))
            if len(p) == 5 and p[3] == service:
                alive[p[4]] = sample.kind == zenoh.SampleKind.PUT
        self._tokens.append(self.session.liveliness().declare_subscriber(keys.all_alive(site), on_sample, history=True))

    def liveliness_token(self, key: str) -> None:
        if self.session is None:
            raise RuntimeError("bus is not open")
        self._tokens.append(self.session.liveliness().declare_token(key))

    def stats(self) -> dict:
        return {
            "mode": self.cfg.mode,
            "connected": self.connected(),
            "published": self.published_total,
            "publish_errors": self.publish_errors,
            "rejected": self.rejected_total,
            "subscriptions": {
                s.key: {"received": s.stats.received, "handled": s.stats.handled, "overflow": s.stats.overflow,
                        "rejected": dict(s.stats.rejected), "handler_errors": s.stats.handler_errors,
                        "dispatcher": s.worker.stats(time.monotonic()) if s.worker else None}
                for s in self._subs
            },
        }


def run_router(listen: list[str], stop: threading.Event | None = None) -> None:
    """Run a Zenoh router in this process (the same router code as ``zenohd``)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps(listen))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf):
        log.info("zenoh router listening on %s", ", ".join(listen))
        (stop or threading.Event()).wait()


def _accepts_tcp(endpoint: str, timeout_s: float = 0.5) -> bool:
    """Whether something accepts a TCP connection at a tcp/ or tls/ endpoint (HOST:PORT)."""
    m = re.match(r"^(?:tcp|tls)/\[?([^\]]+?)\]?:(\d+)(?:#.*)?$", endpoint)
    if not m:
        return False
    try:
        socket.create_connection((m.group(1), int(m.group(2))), timeout=timeout_s).close()
        return True
    except OSError:
        return False
