"""The alarm service: tracks and camera states from the bus -> AlarmEngine -> SQLite -> alarm events.

The shell owns the threads, the clock, the store and the bus; the rules live in the engine.
Every change is committed to ``<data_dir>/alarms.db`` before it is published; a change the bus
did not take (no router) stays marked unpublished and goes out as soon as the bus is back. On
start, open alarms are restored into the engine and their latest state is published again.
"""
from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any, Callable, Iterable

from fastapi import FastAPI
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from services.common import keys, secrets
from services.common.config.site import BusConfig, Site
from services.common.schema import ALARM_KINDS, CameraState, Tracks
from services.common.service import Service
from services.dashboard import mount as mount_dashboard

from .api import alarm_routes
from .engine import AlarmEngine
from .lifecycle import AlarmChange
from .store import AlarmStore

log = logging.getLogger(__name__)


def bad_track(d: dict) -> str | None:
    """Why a track of a Tracks message cannot be used (beyond the schema's own checks), or None."""
    if not isinstance(d.get("id"), int) or isinstance(d.get("id"), bool):
        return "track id must be an integer"
    if not all(isinstance(d.get(k, 0.0), (int, float)) and not isinstance(d.get(k, 0.0), bool) for k in ("vx", "vy", "vz", "age_s")):
        return "velocities and age_s must be numbers"
    return None


class AlarmService(Service):
    name = "alarm"
    tick_s = 0.5

    def __init__(self, site: Site, host: str | None = None, port: int | None = None, data_dir: str | Path | None = None,
                 bus_cfg: BusConfig | None = None, clock: Callable[[], float] = time.time):
        self.clock = clock
        self.engine = AlarmEngine(site)
        self.store = AlarmStore(Path(data_dir or site.storage.data_dir) / "alarms.db")
        self._lock = threading.RLock()
        self._closed = False
        self._pending = True  # there may be unpublished changes in the store
        self.rejected: Counter = Counter()  # messages the bus decoded but the rules cannot use
        self.changes: Counter = Counter()  # state -> changes committed
        self.published: Counter = Counter()  # state -> changes published
        opened = self.store.open_alarms()
        self.engine.restore([c for _, c in opened], next_seq=self.store.alarm_count())
        self._republish = [cid for cid, _ in opened]
        ep = site.services.alarm
        super().__init__(site, "main", host or ep.host, port or ep.port, bus_cfg)
        if opened:
            log.info("alarm: restored %d open alarm(s) from %s", len(opened), self.store.path)

    # ------------------------------------------------------------------ hooks
    def on_bus_open(self) -> None:
        self.bus.subscribe(keys.all_tracks(self.site.site), self._on_tracks, Tracks, maxsize=1024)
        self.bus.subscribe(keys.all_camera_states(self.site.site), self._on_camera_state, CameraState)
        self.dashboard.subscribe(tracks=False, camera_states=False)  # it gets those from the handlers below

    def start_workers(self) -> None:
        self.engine.expect_camera_reports(self.clock())
        self.spawn(self._ticker, "tick")

    def stop_workers(self) -> None:
        with self._lock:
            self._closed = True
            self.store.close()

    def readyz_details(self) -> dict[str, Any]:
        return {"api_token": self._token_note()}

    def details(self) -> dict[str, Any]:
        with self._lock:
            open_alarms = [a.alarm_id for a in self.engine.open_alarms()]
        return {
            "alarms": {"open": open_alarms, "changes": dict(self.changes), "published": dict(self.published)},
            "inputs": {"rejected": dict(self.rejected), "out_of_order_samples": self.engine.dropped_samples},
            "store": self.store.path,
            "api_token": self._token_note(),
            "dashboard": self.dashboard.stats(),
        }

    def metric_families(self) -> Iterable:
        with self._lock:
            alarms = self.engine.open_alarms()
        g = GaugeMetricFamily("eldercare_alarm_open", "Open alarms", labels=["kind"])
        for kind in ALARM_KINDS:
            g.add_metric([kind], sum(1 for a in alarms if a.kind == kind))
        yield g
        c = CounterMetricFamily("eldercare_alarm_changes", "Alarm state changes committed", labels=["state"])
        for state, n in sorted(self.changes.items()):
            c.add_metric([state], n)
        yield c
        c = CounterMetricFamily("eldercare_alarm_input_rejected", "Decoded messages the rules could not use", labels=["reason"])
        for reason, n in sorted(self.rejected.items()):
            c.add_metric([reason], n)
        yield c

    def add_routes(self, app: FastAPI) -> None:
        app.include_router(alarm_routes(self))
        self.dashboard = mount_dashboard(self, app, alarm_seed=lambda: self.store.query(limit=50))  # GET /, /events

    # ------------------------------------------------------------------ inputs
    def _on_tracks(self, key: str, msg: Tracks) -> None:
        room = keys.parts(key)[2]
        why = None
        if room not in self.engine.rooms:
            why = "tracks: unknown room"
        elif msg.room and msg.room != room:
            why = "tracks: room differs from its key"
        else:
            why = next((w for w in map(bad_track, (*msg.tracks, *msg.lost)) if w), None)
        if why:
            self.rejected[why] += 1
            log.warning("alarm: dropped a tracks message on %s: %s", key, why)
            return
        self.dashboard.on_tracks(key, msg)
        self.observe(room, msg.t_ns / 1e9, msg.track_list(), msg.lost_list())

    def _on_camera_state(self, key: str, msg: CameraState) -> None:
        self.dashboard.on_camera_state(key, msg)
        p = keys.parts(key)
        room, camera = p[2], p[4]
        with self._lock:
            try:
                changes = self.engine.camera_state(room, camera, msg.t_ns / 1e9, msg.state)
            except KeyError:
                self.rejected["camera-state: unknown camera"] += 1
                return
            self._emit(changes)

    def observe(self, room: str, t: float, tracks, lost) -> list[AlarmChange]:
        """One tracker iteration (what the bus handler calls)."""
        with self._lock:
            changes = self.engine.observe(room, t, tracks, lost)
            self._emit(changes)
        return changes

    def act(self, alarm_id: str, action: str, by: str) -> AlarmChange:
        """``acknowledge`` or ``resolve`` on behalf of a person (raises KeyError / TransitionError)."""
        with self._lock:
            t = self.clock()
            change = self.engine.ack(alarm_id, t, by) if action == "acknowledge" else self.engine.resolve(alarm_id, t, by)
            self._emit([change])
        return change

    def api_token(self) -> str | None:
        return secrets.secret("api_token")

    def _token_note(self) -> str:
        if self.api_token() is None:
            return "not configured: POST /alarms/{id}/ack and /resolve answer 503 (set ELDERCARE_API_TOKEN or the secret file api_token)"
        return f"configured ({secrets.describe('api_token')})"

    # ----------------------------------------------------------------- output
    def _ticker(self) -> None:
        while not self.stopping.wait(self.tick_s):
            with self._lock:
                if self._closed:
                    return
                self._emit(self.engine.tick(self.clock()))
                self._flush()

    def _emit(self, changes: list[AlarmChange]) -> None:
        """Commit each change to disk, then publish it (the caller holds the lock)."""
        if self._closed:
            return
        for c in changes:
            cid = self.store.record(c)
            self.changes[c.state] += 1
            log.info("alarm %s: %s (%s)", c.alarm_id, c.state, c.reason)
            if self._pending or self._republish:
                self._flush()  # older changes first: the bus sees them in order
            else:
                self._publish(cid, c)

    def _publish(self, cid: int, c: AlarmChange) -> None:
        if not self.bus.connected():
            self._pending = True
            return
        if self.bus.publish(c.key(self.site.site), c.to_event(self.site.site, self.next_seq(), f"{self.name}/{self.instance}")):
            self.store.mark_published(cid)
            self.published[c.state] += 1
        else:
            self._pending = True

    def _flush(self) -> None:
        """Publish what a crash or a missing router left unpublished, and once the open alarms restored at start."""
        if not self.bus.connected() or not (self._pending or self._republish):
            return
        self._pending = False
        pending = self.store.unpublished()
        for cid, c in pending:
            self._publish(cid, c)
        again = set(self._republish) - {cid for cid, _ in pending}
        self._republish = []
        for cid, c in self.store.open_alarms():
            if cid in again:
                self._publish(cid, c)
