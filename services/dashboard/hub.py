"""The dashboard's shell on the bus: subscriptions in, a locked :class:`SiteView`, events out.

It subscribes to the tracks of every room, every alarm event, every service status, every
camera state and the liveliness tokens of the site, and feeds them to the pure view.  Bus
handlers only update the view under a lock; the HTTP side (:mod:`.routes`) reads from it.
"""
from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from typing import Any, Callable

import zenoh

from services.common import keys
from services.common.bus import Bus
from services.common.clock import Stamps
from services.common.config.site import Site
from services.common.messages import ServiceStatus
from services.common.schema import AlarmEvent, CameraState, Track, Tracks

from .layout import site_layout
from .view import Seen, SiteView, alarm_from_event

log = logging.getLogger(__name__)


def usable_tracks(items: list[dict]) -> list[Track]:
    """The tracks of a message that can be drawn (an integer id, finite numbers); the others are skipped."""
    out = []
    for d in items:
        if isinstance(d.get("id"), bool) or not isinstance(d.get("id"), int):
            continue
        t = Track.from_dict(d)
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (t.x, t.y, t.z)):
            out.append(t)
    return out


class Dashboard:
    """Live state of one site for the web page; ``subscribe()`` once the bus is open."""

    def __init__(self, site: Site, bus: Bus, *, clock: Callable[[], float] = time.time,
                 alarm_seed: Callable[[], list[dict]] | None = None, stopping: threading.Event | None = None,
                 rate_hz: float = 5.0, trail_s: float = 30.0, height_s: float = 60.0):
        if not 0.1 <= rate_hz <= 30.0:
            raise ValueError(f"rate_hz must be between 0.1 and 30 updates per second (got {rate_hz})")
        self.site, self.bus, self.clock = site, bus, clock
        self.stamps = Stamps()  # each room's tracker's times on this clock: one stamped years ahead must not hide the next
        self.stopping = stopping or threading.Event()
        self.rate_hz = rate_hz
        self.view = SiteView(site, sample_s=min(0.2, 1.0 / rate_hz), height_s=height_s, gone_keep_s=trail_s)
        self.layout = site_layout(site, trail_s, height_s)
        self.lock = threading.Lock()
        self.clients = 0
        self.events_sent = 0
        self.skipped: Counter = Counter()  # reason -> messages the dashboard could not draw
        self._liveliness = None
        self._seed = alarm_seed

    # ---------------------------------------------------------------- inputs
    def subscribe(self, tracks: bool = True, camera_states: bool = True) -> None:
        """Declare the subscriptions (call from the service's ``on_bus_open``).

        A service that already subscribes to the tracks or camera states passes False and hands
        those messages to :meth:`on_tracks` / :meth:`on_camera_state` from its own handlers
        (one subscription per key: the bus counts each bad message once).
        """
        site = self.site.site
        if self._seed is not None:
            try:
                seed = self._seed()
                with self.lock:
                    for a in seed:
                        self.view.alarms.update(a)
            except Exception:  # the history is a nicety here; the bus brings every change after this
                log.exception("dashboard: cannot read the alarm history")
        if tracks:
            self.bus.subscribe(keys.all_tracks(site), self.on_tracks, Tracks, maxsize=64, latest_only=True)
        if camera_states:
            self.bus.subscribe(keys.all_camera_states(site), self.on_camera_state, CameraState)
        self.bus.subscribe(keys.all_alarms(site), self._on_alarm, AlarmEvent)
        self.bus.subscribe(keys.all_status(site), self._on_status, ServiceStatus)
        if self.bus.session is not None:
            try:
                self._liveliness = self.bus.session.liveliness().declare_subscriber(keys.all_alive(site), self._on_alive, history=True)
            except zenoh.ZError as exc:
                log.warning("dashboard: no liveliness subscription (%s); health comes from status messages only", exc)

    def on_tracks(self, key: str, msg: Tracks) -> None:
        room = keys.parts(key)[2]
        if room not in self.view.rooms or (msg.room and msg.room != room):
            self.skipped["tracks: unknown room or room differs from its key"] += 1
            return
        tracks, lost = usable_tracks(msg.tracks), usable_tracks(msg.lost)
        if len(tracks) + len(lost) < len(msg.tracks) + len(msg.lost):
            self.skipped["tracks: a track without an integer id or numeric position"] += 1
        with self.lock:
            self.view.rooms[room].observe(self.stamps.at(room, msg.t_ns / 1e9, self.clock()), tracks, lost)

    def _on_alarm(self, key: str, msg: AlarmEvent) -> None:
        with self.lock:
            self.view.alarms.update(alarm_from_event(msg))

    def _on_status(self, key: str, msg: ServiceStatus) -> None:
        try:
            own = key == keys.status(self.site.site, msg.service, msg.instance)
        except ValueError:  # a service or instance name no key could have
            own = False
        if not own:  # each service may put its own status only (ACL): one must not report "alarm/main ready" for another
            self.skipped["status: not on its own service's key"] += 1
            return
        with self.lock:
            self.view.health.status(msg.service, msg.instance, msg.ready, msg.reasons, self.clock())

    def on_camera_state(self, key: str, msg: CameraState) -> None:
        p = keys.parts(key)
        with self.lock:
            ok = self.view.health.camera(p[2], p[4], msg.state, msg.reason, msg.fps, msg.last_frame_age_s, msg.reconnects, self.clock())
        if not ok:
            self.skipped["camera-state: unknown camera"] += 1

    def _on_alive(self, sample: zenoh.Sample) -> None:  # Zenoh's thread: no Zenoh calls, only the view under its lock
        p = keys.parts(str(sample.key_expr))
        if len(p) != 5:
            return
        with self.lock:
            self.view.health.liveliness(p[3], p[4], sample.kind == zenoh.SampleKind.PUT, self.clock())

    # --------------------------------------------------------------- outputs
    def changes(self, seen: Seen) -> list[tuple[str, Any]]:
        with self.lock:
            out = self.view.changes(seen, self.clock())
        for name, data in out:
            if name == "health":  # goes out every second: a lost router shows within one
                data["bus"] = self.bus.readiness()
        return out

    def snapshot(self) -> dict[str, Any]:
        """Everything the page would get on connecting, as one JSON object."""
        seen = Seen()
        out: dict[str, Any] = {"layout": self.layout, "rooms": {}}
        for name, data in self.changes(seen):
            if name == "room":
                out["rooms"][data["room"]] = data
            else:
                out[name] = data
        return out

    def stats(self) -> dict[str, Any]:
        return {"clients": self.clients, "events_sent": self.events_sent, "skipped": dict(self.skipped)}
