"""The MQTT bridge's shell (``eldercare mqtt``): the bus in, Home Assistant's broker out.

Threads:
- bus dispatchers hand alarm events, camera states, statuses and tracks to the core (under a
  lock) and wake the ``sync`` worker; Zenoh liveliness does the same for services coming and going;
- ``sync`` publishes, retained, every state topic whose payload changed (within one wake-up of
  the bus message, and every ``tick_s`` for what time alone changes: a camera gone silent); after
  each (re)connect to the broker and each Home Assistant birth message (``online`` on
  ``mqtt.birth_topic``) it sends every discovery config and every state again;
- ``acknowledge`` takes the presses of the rooms' Acknowledge buttons and acknowledges their open
  alarms through the alarm service's REST API (``POST /alarms/<id>/ack``, bearer ``api_token``,
  ``by`` = ``mqtt.ack_by``: the alarm's history records it);
- ``history`` reads the open alarms from the alarm service at start (the bus keeps no history),
  retried until it answers; the bridge is not ready until then.

Not ready (``/readyz`` 503) while the broker is not connected (a refused login says so and what
to check), the alarm history is not read, or the bus is down.
"""
from __future__ import annotations

import json
import logging
import queue
import threading
import time
import urllib.parse
import urllib.request
from typing import Any, Callable, Iterable

import zenoh
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from services.common import keys
from services.common.clock import SteadyClock
from services.common.config.site import BusConfig, Site
from services.common.messages import ServiceStatus
from services.common.schema import AlarmEvent, CameraState, Tracks
from services.common.secrets import describe, secret
from services.common.service import Service
from services.dashboard.hub import usable_tracks
from services.dashboard.view import alarm_from_event
from services.notify.channels import post_json
from services.notify.service import alarm_api_url

from .broker import Broker
from .discovery import discovery_messages
from .home import OPEN, PRESS, HomeState, iso
from .topics import Topics

log = logging.getLogger(__name__)


class MqttBridge(Service):
    name = "mqtt"
    tick_s = 0.5
    request_timeout_s = 10.0

    def __init__(self, site: Site, host: str | None = None, port: int | None = None, bus_cfg: BusConfig | None = None,
                 clock: Callable[[], float] | None = None):
        self.cfg = site.mqtt
        self.clock = clock or SteadyClock()  # what is silent for stale_s is measured on a clock that never steps
        self.topics = Topics(site, self.cfg)
        self.discovery = discovery_messages(site, self.cfg)  # raises ValueError on entity ids that collide
        self.home = HomeState(site, self.cfg, started=self.clock())
        self.alarm_url = alarm_api_url(site).rstrip("/")
        self._lock = threading.Lock()  # the core
        self._wake = threading.Condition()
        self._dirty = False
        self._resync = False
        self._published: dict[str, str] = {}
        self._presses: queue.Queue = queue.Queue(maxsize=64)
        self.history_read = False
        self.history_error: str | None = None
        self.sent = 0
        self.resyncs = 0
        self.presses = 0
        self.acks: dict[str, int] = {}
        self._liveliness = None
        self.broker = Broker(self.cfg, self.cfg.client_id or f"eldercare-{site.site}", self.topics.bridge, secret("mqtt_password"),
                             site._base_dir, on_connect=self._on_broker_connect, on_message=self._on_broker_message)
        self.broker.subscribe(self.cfg.birth_topic)
        self.broker.subscribe(self.topics.own_configs)  # to take back the entities of rooms and cameras no longer in the site
        self._configs = {topic for topic, _ in self.discovery}
        self.removed: list[str] = []
        for room in site.rooms:
            self.broker.subscribe(self.topics.room(room.id, "ack"))
        ep = site.services.mqtt
        super().__init__(site, "main", host or ep.host, port or ep.port, bus_cfg)

    # ----------------------------------------------------------------- hooks
    def on_bus_open(self) -> None:
        site = self.site.site
        self.bus.subscribe(keys.all_alarms(site), self._on_alarm, AlarmEvent)
        self.bus.subscribe(keys.all_camera_states(site), self._on_camera_state, CameraState)
        self.bus.subscribe(keys.all_status(site), self._on_status, ServiceStatus)
        self.bus.subscribe(keys.all_tracks(site), self._on_tracks, Tracks, maxsize=64, latest_only=True)
        try:
            self._liveliness = self.bus.session.liveliness().declare_subscriber(keys.all_alive(site), self._on_alive, history=True)
        except (zenoh.ZError, AttributeError) as exc:
            log.error("mqtt: no liveliness subscription (%s); services count as online only while their status is fresh", exc)

    def start_workers(self) -> None:
        self.broker.start()
        self.spawn(self._sync, "sync")
        self.spawn(self._acknowledge, "acknowledge")
        self.spawn(self._read_history, "history")

    def stop_workers(self) -> None:
        with self._wake:
            self._wake.notify_all()
        self.broker.stop()

    def readiness(self) -> list[str]:
        out = []
        reason = self.broker.readiness()
        if reason:
            out.append(reason)
        if not self.history_read:
            out.append(f"alarm history: not read yet from {self.alarm_url}" + (f" ({self.history_error})" if self.history_error else ""))
        return out

    def readyz_details(self) -> dict[str, Any]:
        return {"api_token": self._token_note()}

    def details(self) -> dict[str, Any]:
        with self._lock:
            open_alarms = [a["alarm_id"] for a in self.home.open_alarms(kinds=("fall", "zone", "inactivity", "camera_offline"))]
        return {"mqtt": {
            "broker": self.broker.where, "connected": self.broker.connected.is_set(), "error": self.broker.error,
            "connects": self.broker.connects, "refused": self.broker.refused, "tls": self.cfg.tls,
            "user": self.cfg.username, "password": describe("mqtt_password"),
            "topics": self.topics.base, "discovery_prefix": self.cfg.discovery_prefix, "entities": len(self.discovery),
            "publish_positions": self.cfg.publish_positions, "published": self.sent, "resyncs": self.resyncs,
            "alarm_api": self.alarm_url, "api_token": self._token_note(), "history_read": self.history_read,
            "open_alarms": open_alarms, "presses": self.presses, "acknowledged": dict(self.acks),
        }}

    def metric_families(self) -> Iterable:
        g = GaugeMetricFamily("eldercare_mqtt_connected", "1 while the bridge is connected to the MQTT broker")
        g.add_metric([], 1.0 if self.broker.connected.is_set() else 0.0)
        yield g
        c = CounterMetricFamily("eldercare_mqtt_published", "State and discovery messages published to the broker")
        c.add_metric([], self.sent)
        yield c
        c = CounterMetricFamily("eldercare_mqtt_refused", "Connections the broker refused (wrong credentials, ...)")
        c.add_metric([], self.broker.refused)
        yield c
        c = CounterMetricFamily("eldercare_mqtt_presses", "Acknowledge button presses received")
        c.add_metric([], self.presses)
        yield c

    def _token_note(self) -> str:
        if secret("api_token") is None:
            return ("not configured: the Acknowledge buttons cannot acknowledge "
                    "(set ELDERCARE_API_TOKEN or the secret file api_token, the alarm service's token)")
        return f"configured ({describe('api_token')})"

    # ------------------------------------------------------------ bus inputs
    def _changed(self) -> None:
        with self._wake:
            self._dirty = True
            self._wake.notify_all()

    def _on_alarm(self, key: str, msg: AlarmEvent) -> None:
        with self._lock:
            self.home.alarm(alarm_from_event(msg))
        self._changed()

    def _on_camera_state(self, key: str, msg: CameraState) -> None:
        p = keys.parts(key)
        with self._lock:
            self.home.camera(p[2], p[4], msg.state, msg.reason, self.clock())
        self._changed()

    def _on_status(self, key: str, msg: ServiceStatus) -> None:
        with self._lock:
            self.home.status(msg.service, msg.instance, msg.ready, msg.reasons, msg.details, self.clock())
        self._changed()

    def _on_tracks(self, key: str, msg: Tracks) -> None:
        room = keys.parts(key)[2]
        if msg.room and msg.room != room:
            return
        with self._lock:
            # the bridge's clock, not the capture time: a skewed camera clock must not make a room look silent
            self.home.observe(room, self.clock(), usable_tracks(msg.tracks))
        self._changed()

    def _on_alive(self, sample: zenoh.Sample) -> None:  # Zenoh's thread: no Zenoh calls
        p = keys.parts(str(sample.key_expr))
        if len(p) != 5:
            return
        with self._lock:
            self.home.alive(p[3], p[4], sample.kind == zenoh.SampleKind.PUT)
        self._changed()

    # ---------------------------------------------------------- broker inputs
    def _on_broker_connect(self) -> None:  # paho's thread
        with self._wake:
            self._resync = True
            self._wake.notify_all()

    def _on_broker_message(self, topic: str, payload: bytes, retained: bool = False) -> None:  # paho's thread
        if self.topics.is_own_config(topic):
            if payload and topic not in self._configs:
                # a room or camera renamed or removed from the site file: an empty retained config deletes
                # the entity in Home Assistant (only under this site's own node id: nothing else is touched)
                log.info("mqtt: %s is not an entity of the site any more; removing it from Home Assistant", topic)
                if self.broker.publish(topic, ""):
                    self.removed.append(topic)
            return
        if topic == self.cfg.birth_topic:
            if payload.strip().lower() == b"online":
                log.info("mqtt: Home Assistant is online; sending discovery and state again")
                self._on_broker_connect()
            return
        room = self.topics.ack_room(topic)
        if room is None:
            return
        if payload.strip() != PRESS.encode():
            log.warning("mqtt: ignored %r on %s (the Acknowledge button sends %s)", payload[:40], topic, PRESS)
            return
        if retained:  # a press kept by the broker would acknowledge whatever is open at each reconnect
            log.warning("mqtt: ignored a retained %s on %s (a press is sent, not kept)", PRESS, topic)
            return
        try:
            self._presses.put_nowait((room, self.clock()))
        except queue.Full:
            log.warning("mqtt: too many Acknowledge presses queued; dropped one for room %s", room)

    # --------------------------------------------------------------- workers
    def _sync(self) -> None:
        while not self.stopping.is_set():
            with self._wake:
                self._wake.wait_for(lambda: self._dirty or self._resync or self.stopping.is_set(), timeout=self.tick_s)
                self._dirty = False
                resync, self._resync = self._resync, False
            if self.stopping.is_set():
                return
            if not self.broker.connected.is_set():
                continue  # every (re)connect asks for a full resync again
            if resync:
                self.resyncs += 1
                self._published = {}
                for topic, payload in self.discovery:
                    if self.broker.publish(topic, json.dumps(payload, separators=(",", ":"))):
                        self.sent += 1
            with self._lock:
                states = self.home.states(self.clock(), self.bus.readiness())
            for topic, payload in states.items():
                if self._published.get(topic) != payload and self.broker.publish(topic, payload):
                    self._published[topic] = payload
                    self.sent += 1

    def _read_history(self) -> None:
        """The open alarms from the alarm service, retried until it answers (the bus keeps no history)."""
        delay = 1.0
        while not self.stopping.is_set():
            rows: list[dict] = []
            try:
                for state in OPEN:
                    url = f"{self.alarm_url}/alarms?" + urllib.parse.urlencode({"state": state, "limit": 1000})
                    with urllib.request.urlopen(url, timeout=self.request_timeout_s) as resp:
                        rows += json.loads(resp.read())
            except (OSError, ValueError) as exc:
                self.history_error = f"{exc}"
                self.stopping.wait(delay)
                delay = min(delay * 2, 15.0)
                continue
            with self._lock:
                for row in rows:
                    if isinstance(row, dict) and isinstance(row.get("alarm_id"), str):
                        self.home.alarm({**row, "t": float(row.get("t") or 0), "started": float(row.get("started") or 0)})
            self.history_read, self.history_error = True, None
            log.info("mqtt: %d open alarm(s) read from %s", len(rows), self.alarm_url)
            self._changed()
            return

    def _acknowledge(self) -> None:
        while not self.stopping.is_set():
            try:
                room, pressed = self._presses.get(timeout=0.5)
            except queue.Empty:
                continue
            self.presses += 1
            with self._lock:
                ids = self.home.to_acknowledge(room)
            result: dict[str, Any] = {"pressed": iso(pressed), "by": self.cfg.ack_by, "acknowledged": [], "errors": []}
            token = secret("api_token")
            if not self.history_read:
                result["result"] = (f"not acknowledged: the open alarms are not read yet from the alarm service at {self.alarm_url}"
                                    f" ({self.history_error or 'asking'}); press again in a moment")
                log.error("mqtt: Acknowledge pressed for room %s before the open alarms were read from %s", room, self.alarm_url)
            elif not ids:
                result["result"] = "nothing to acknowledge: no alarm of this room is waiting for an answer"
            elif token is None:
                result["result"] = "not acknowledged: the bridge has no api_token (the alarm service's token)"
                log.error("mqtt: Acknowledge pressed for room %s, but no api_token is configured: alarm(s) %s stay open", room, ", ".join(ids))
            else:
                for alarm_id in ids:
                    r = post_json(f"{self.alarm_url}/alarms/{urllib.parse.quote(alarm_id)}/ack", {"by": self.cfg.ack_by},
                                  {"Authorization": f"Bearer {token}"}, self.request_timeout_s, self.clock)
                    if r.outcome == "sent" or (r.error or "").startswith("HTTP 409"):  # 409: answered or closed meanwhile
                        result["acknowledged"].append(alarm_id)
                        self.acks[room] = self.acks.get(room, 0) + 1
                        log.info("mqtt: alarm %s acknowledged from Home Assistant (by %s)", alarm_id, self.cfg.ack_by)
                    else:
                        result["errors"].append(f"{alarm_id}: {r.error}")
                        log.error("mqtt: could not acknowledge alarm %s: %s", alarm_id, r.error)
                result["result"] = "acknowledged" if not result["errors"] else "failed"
            with self._lock:
                self.home.acknowledged(room, result)
            self._changed()
