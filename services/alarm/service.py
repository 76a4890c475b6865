"""The alarm service: tracks and camera states from the bus -> AlarmEngine -> SQLite -> alarm events.

The shell owns the threads, the clock, the store and the bus; the rules live in the engine.
Every change is committed to ``<data_dir>/alarms.db`` before it is published; a change the bus
did not take (no router) stays marked unpublished and goes out as soon as the bus is back. On
start, open alarms are restored into the engine and their latest state is published again.

A fall is never held back by a fault (docs/RELIABILITY.md): when the store cannot write (disk
full, I/O error) the change is published at once anyway and held in memory, the fault is loud
(an error log, ``/readyz`` 503, ``/status``, and a ``not_watching`` alarm for every room that
notify sends out), and what was held is written, in order, as soon as the store writes again.
The room-watch rule (:mod:`.watching`) raises ``not_watching`` alarms for rooms whose cameras
are all offline or whose tracker is silent, and sends the optional heartbeat.
"""
from __future__ import annotations

import logging
import sqlite3
import threading
from collections import Counter
from pathlib import Path
from typing import Any, Callable, Iterable

from fastapi import FastAPI
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from services.common import keys, secrets
from services.common.clock import Stamps, SteadyClock
from services.common.config.site import BusConfig, Site
from services.common.messages import ServiceStatus
from services.common.schema import ALARM_KINDS, CameraState, Tracks
from services.common.service import Service, fail_start
from services.dashboard import mount as mount_dashboard

from .api import alarm_routes
from .engine import AlarmEngine
from .lifecycle import AlarmChange
from .store import AlarmStore, StoreError
from .watching import KIND as NOT_WATCHING
from .watching import Heartbeat, RoomWatch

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
    probe_s = 10.0  # how often the store is checked for writes while nothing else writes
    tokens = ("api_token",)
    notify_status_stale_s = 30.0  # notify's status comes every 2 s; none for this long pauses the heartbeat

    def __init__(self, site: Site, host: str | None = None, port: int | None = None, data_dir: str | Path | None = None,
                 bus_cfg: BusConfig | None = None, clock: Callable[[], float] | None = None):
        # the rules' clock never steps (services/common/clock.py); the trackers' and cameras' times are put on it
        self.clock = clock = clock or SteadyClock()
        self.stamps = Stamps()
        self.engine = AlarmEngine(site)
        try:
            self.store = AlarmStore(Path(data_dir or site.storage.data_dir) / "alarms.db")
            opened = self.store.open_alarms()
            count = self.store.alarm_count()
        except (StoreError, sqlite3.Error, OSError, ValueError) as exc:
            raise fail_start(str(exc) if isinstance(exc, StoreError) else
                             f"alarm store {Path(data_dir or site.storage.data_dir) / 'alarms.db'}: cannot be read ({exc})") from None
        self._lock = threading.RLock()
        self._held: list[list] = []  # [change, published] the store could not write yet, in order
        self.store_error: str | None = None
        self.store_failed_at: float | None = None
        self.store_failures = 0
        self._probe_at = 0.0
        self.watch = RoomWatch(site, clock(), next_seq=count)
        self.notify_alive: dict[str, bool] = {}  # notify instance -> alive (Zenoh liveliness)
        self.notify_reasons: list[str] = []  # why notify said it is not ready, in its last status (empty: ready)
        self.notify_status_t = clock()  # when its last status came (from the start: it has that long to send one)
        wcfg = site.reliability.watching
        self.heartbeat = Heartbeat(wcfg.heartbeat_url, wcfg.heartbeat_period_s, wcfg.heartbeat_timeout_s)
        self._closed = False
        self._pending = True  # there may be unpublished changes in the store
        self.rejected: Counter = Counter()  # messages the bus decoded but the rules cannot use
        self.changes: Counter = Counter()  # state -> changes committed
        self.published: Counter = Counter()  # state -> changes published
        self.engine.restore([c for _, c in opened if c.kind != NOT_WATCHING], next_seq=count, now=clock())
        self.watch.restore([c for _, c in opened if c.kind == NOT_WATCHING])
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
        # what notify says of itself: one that cannot reach anybody (every SMS and call failing) pauses the heartbeat
        self.bus.subscribe(keys.status(self.site.site, "notify", "main"), self._on_notify_status, ServiceStatus)
        try:  # whether notify is there: without it nobody would hear of a fall, so the heartbeat pauses
            self.bus.follow_alive(self.site.site, "notify", self.notify_alive)
        except Exception as exc:  # noqa: BLE001 - the heartbeat then pauses: loud outside, never silent
            log.error("alarm: no liveliness subscription (%s); the heartbeat counts notify as gone", exc)

    def start_workers(self) -> None:
        self.engine.expect_camera_reports(self.clock())
        self.engine.watch_from_start(self.clock())
        self.spawn(self._ticker, "tick", heartbeat=True)
        self.spawn(self._beater, "heartbeat", heartbeat=True, stall_s=self.heartbeat.timeout_s + 10.0)

    def stop_workers(self) -> None:
        with self._lock:
            self._closed = True
            self.store.close()

    def readyz_details(self) -> dict[str, Any]:
        return {"api_token": self._token_note()}

    def readiness(self) -> list[str]:
        out = []
        if self.store_error:
            out.append(f"store: cannot write {self.store.path} ({self.store_error}); {len(self._held)} change(s) held in memory, "
                       "published but not yet stored")
        return out

    def protected(self, scope: dict) -> bool:
        return scope.get("method") == "POST" and scope.get("path", "").startswith("/alarms/")

    def details(self) -> dict[str, Any]:
        with self._lock:
            open_alarms = [a.alarm_id for a in self.engine.open_alarms()]
        return {
            "alarms": {"open": open_alarms, "changes": dict(self.changes), "published": dict(self.published)},
            "inputs": {"rejected": dict(self.rejected), "out_of_order_samples": self.engine.dropped_samples,
                       "clock_steps": self.stamps.steps},
            "clock": {"wall_minus_steady_s": round(self.clock.offset(), 3) if hasattr(self.clock, "offset") else None},
            "store": {"path": self.store.path, "error": self.store_error, "held": len(self._held), "failures": self.store_failures,
                      "failing_since": self.store_failed_at},
            "watching": self.watch.status(),
            "heartbeat": {"url_set": self.heartbeat.url is not None, "sent": self.heartbeat.sent, "failed": self.heartbeat.failed,
                          "last_error": self.heartbeat.last_error, "paused": self.heartbeat_paused()},
            "api_token": self._token_note(),
            "dashboard": self.dashboard.stats(),
        }

    def metric_families(self) -> Iterable:
        with self._lock:
            alarms = self.engine.open_alarms()
        g = GaugeMetricFamily("eldercare_alarm_open", "Open alarms", labels=["kind"])
        not_watched = sum(1 for room in self.watch.status().values() if room["alarm"])
        for kind in ALARM_KINDS:
            g.add_metric([kind], not_watched if kind == NOT_WATCHING else sum(1 for a in alarms if a.kind == kind))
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
        with self._lock:
            now = self.clock()
            t = self.stamps.at(key, msg.t_ns / 1e9, now)
            self.observe(room, t, msg.track_list(), msg.lost_list())
            # watched once the rules took it in: a message they fail on (raising here, counted by the bus) is no watching
            self.watch.tracks(room, now)
        self.dashboard.on_tracks(key, msg)

    def _on_notify_status(self, key: str, msg: ServiceStatus) -> None:
        self.notify_reasons = [] if msg.ready else (list(msg.reasons) or ["not ready"])
        self.notify_status_t = self.clock()

    def _on_camera_state(self, key: str, msg: CameraState) -> None:
        self.dashboard.on_camera_state(key, msg)
        p = keys.parts(key)
        room, camera = p[2], p[4]
        with self._lock:
            if (room, camera) not in self.engine.cameras:  # before a clock offset is kept for its key
                self.rejected["camera-state: unknown camera"] += 1
                return
            now = self.clock()
            changes = self.engine.camera_state(room, camera, self.stamps.at(key, msg.t_ns / 1e9, now), msg.state)
            self.watch.camera_state(room, camera, now, msg.state)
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
            if self.watch.owns(alarm_id):
                change = self.watch.act(alarm_id, action, t, by)
            else:
                change = self.engine.ack(alarm_id, t, by) if action == "acknowledge" else self.engine.resolve(alarm_id, t, by)
            self._emit([change])
        return change

    def api_token(self) -> str | None:
        return self.bearer_token()

    def _token_note(self) -> str:
        if self.api_token() is None:
            return "not configured: POST /alarms/{id}/ack and /resolve answer 503 (set ELDERCARE_API_TOKEN or the secret file api_token)"
        return f"configured ({secrets.describe('api_token')})"

    # ----------------------------------------------------------------- output
    def _ticker(self) -> None:
        while not self.stopping.wait(self.tick_s):
            self.beat()
            with self._lock:
                if self._closed:
                    return
                now = self.clock()
                if not self.bus.connected():
                    self.engine.deaf(now)
                self._emit(self.engine.tick(now))
                self._check_store(now)
                self._emit(self.watch.tick(now))
                self._flush()

    def heartbeat_paused(self) -> str | None:
        """Why the heartbeat is not sent now (None: every room is watched and someone would be told)."""
        with self._lock:
            rooms = [r for r, st in self.watch.status().items() if not st["watched"] or st["alarm"]]
            if rooms:
                return f"not watched: {', '.join(rooms)}"
            if self.store_error:
                return "the alarm store cannot write"
        problems = self.supervisor.reasons()
        if problems:
            return problems[0]
        if not any(self.notify_alive.values()):
            return "notify is not running (nobody would be told of a fall)"
        if self.notify_reasons:
            return f"notify is not ready: {self.notify_reasons[0]}"
        silent = self.clock() - self.notify_status_t
        if silent > self.notify_status_stale_s:  # there (its token) but not saying how it is: it may not work either
            return f"notify has sent no status for {silent:.0f} s"
        return None

    def _beater(self) -> None:
        """The dead man's switch: a GET every minute while every room is watched and notify is there."""
        while not self.stopping.wait(1.0):
            self.beat()
            now = self.clock()
            if self.heartbeat.due(now) and self.heartbeat_paused() is None:
                self.heartbeat.send(now)

    def _emit(self, changes: list[AlarmChange]) -> None:
        """Commit each change to disk, then publish it (the caller holds the lock).  A change the
        store cannot take is published anyway and held in memory until the store writes again."""
        if self._closed:
            return
        for c in changes:
            self.changes[c.state] += 1
            log.info("alarm %s: %s (%s)", c.alarm_id, c.state, c.reason)
            cid = self._record(c)
            if cid is None:
                self._held.append([c, False])
                self._flush(force=True)
            elif self._pending or self._republish:
                self._flush()  # older changes first: the bus sees them in order
            else:
                self._publish(cid, c)

    def _record(self, c: AlarmChange) -> int | None:
        if self._held:  # keep the order on disk: nothing newer is written before what is held
            self._write_held()
            if self._held:
                return None
        try:
            return self.store.record(c)
        except StoreError as exc:
            self._store_failed(str(exc))
            return None

    def _store_failed(self, error: str) -> None:
        self.store_failures += 1
        if self.store_error is None:
            self.store_failed_at = self.clock()
            log.error("ALARM STORE FAILING: %s; alarms are still published and notified, and held in memory until it "
                      "writes again", error)
        self.store_error = error.split(": ", 1)[-1] if error.startswith("alarm store") else error
        self.watch.store(self.store_error)

    def _write_held(self) -> None:
        """Write what the store could not take, oldest first; stop at the first failure."""
        while self._held:
            c, published = self._held[0]
            try:
                cid = self.store.record(c)
                if published:
                    self.store.mark_published(cid)
            except StoreError as exc:
                self._store_failed(str(exc))
                return
            self._held.pop(0)
        if self.store_error is not None:
            log.warning("alarm store writes again: every held change is written (it failed for %.0f s)",
                        self.clock() - (self.store_failed_at or self.clock()))
            self.store_error, self.store_failed_at = None, None
            self.watch.store(None)

    def _check_store(self, now: float) -> None:
        """While failing, retry every tick; otherwise probe now and then, so a full disk is known
        before the next fall needs it."""
        if self._held:
            self._write_held()
            return
        if self.store_error is None and now < self._probe_at:
            return
        self._probe_at = now + self.probe_s
        problem = self.store.writable()
        if problem:
            self._store_failed(problem)
        elif self.store_error is not None:
            self._write_held()

    def _publish(self, cid: int | None, c: AlarmChange) -> bool:
        if not self.bus.connected():
            self._pending = True
            return False
        if self.bus.publish(c.key(self.site.site), c.to_event(self.site.site, self.next_seq(), f"{self.name}/{self.instance}")):
            self.published[c.state] += 1
            if cid is not None:
                try:
                    self.store.mark_published(cid)
                except StoreError as exc:  # published twice after a restart at worst; notify drops repeats
                    self._store_failed(str(exc))
            return True
        self._pending = True
        return False

    def _flush(self, force: bool = False) -> None:
        """Publish what a crash or a missing router left unpublished, and once the open alarms restored
        at start; then what the store could not take."""
        if not self.bus.connected() or not (self._pending or self._republish or force):
            if not self.bus.connected():
                self._pending = True
            return
        self._pending = False
        try:
            pending = self.store.unpublished()
        except (StoreError, sqlite3.Error) as exc:
            self._store_failed(str(exc))
            pending = []
        for cid, c in pending:
            self._publish(cid, c)
        again = set(self._republish) - {cid for cid, _ in pending}
        self._republish = []
        if again:
            for cid, c in self.store.open_alarms():
                if cid in again:
                    self._publish(cid, c)
        for item in self._held:
            if not item[1]:
                item[1] = self._publish(None, item[0])
