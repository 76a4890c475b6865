"""What the dashboard shows, as a pure core: the site's rooms, people, alarms and health.

No I/O and no clock of its own: the shell feeds it bus messages (with their capture times) and
asks for what changed since a client's last look (``changes``), passing ``now``.  A client is a
:class:`Seen` (the versions it has already been sent), so one code path serves the first
snapshot (nothing seen yet) and every update after it.

People are kept as decimated samples (one per ``sample_s`` per track) over the last
``height_s`` seconds: enough for a trail on the map (last ``trail_s``) and a height-over-time
chart.  Nothing here is an image, and nothing can be turned into one: positions, heights,
states and reasons only.
"""
from __future__ import annotations

import math
import re
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Iterable

from services.common.config.site import Site
from services.common.schema import AlarmEvent, Track

_COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")
OPEN_STATES = ("suspected", "confirmed", "acknowledged")


def _r(v: float, nd: int = 3) -> float:
    return round(float(v), nd)


# ------------------------------------------------------------------ people
@dataclass
class Person:
    """One track as the dashboard draws it."""

    id: int
    colour: str = "#808080"
    live: bool = True
    last_t: float = 0.0
    gone_t: float | None = None
    cameras: list[str] = field(default_factory=list)
    samples: deque = field(default_factory=deque)  # (n, t, x, y, z), n = the room's sample counter
    changed: int = 0  # room version at which live/colour/cameras last changed

    def to_dict(self, since: int) -> dict[str, Any]:
        return {"id": self.id, "colour": self.colour, "live": self.live, "cameras": self.cameras,
                "points": [[_r(t, 2), _r(x), _r(y), _r(z)] for n, t, x, y, z in self.samples if n > since]}


class RoomView:
    """The people of one room: positions, trails and heights over time."""

    def __init__(self, room_id: str, sample_s: float = 0.2, height_s: float = 60.0, gone_keep_s: float = 30.0):
        if sample_s <= 0 or height_s <= 0 or gone_keep_s < 0:
            raise ValueError("sample_s and height_s must be positive, gone_keep_s not negative")
        self.room = room_id
        self.sample_s, self.height_s, self.gone_keep_s = sample_s, height_s, gone_keep_s
        self.people: dict[int, Person] = {}
        self.version = 0  # bumped on every change a client must hear of
        self.last_t = 0.0

    def observe(self, t: float, tracks: Iterable[Track], lost: Iterable[Track] = ()) -> None:
        """One tracker iteration: the tracks it reports (the others are gone) and those it lost."""
        if t < self.last_t - 5.0:  # far out of order (a replay, a skewed clock): not the present
            return
        self.last_t = max(self.last_t, t)
        seen = set()
        for tr in tracks:
            seen.add(tr.id)
            p = self.people.get(tr.id)
            if p is None:
                p = self.people[tr.id] = Person(tr.id, changed=self._bump())
            colour = tr.colour if isinstance(tr.colour, str) and _COLOUR.match(tr.colour) else "#808080"
            cameras = [str(c) for c in tr.cameras][:16] if isinstance(tr.cameras, list) else []
            if not p.live or colour != p.colour or cameras != p.cameras:
                p.live, p.gone_t, p.colour, p.cameras, p.changed = True, None, colour, cameras, self._bump()
            if t >= p.last_t + self.sample_s or not p.samples:
                p.samples.append((self._bump(), t, tr.x, tr.y, tr.z))
                p.last_t = t
        for tr in lost:
            seen.discard(tr.id)
        for p in self.people.values():
            if p.live and p.id not in seen:
                p.live, p.gone_t, p.changed = False, t, self._bump()
        self._trim(t)

    def _bump(self) -> int:
        self.version += 1
        return self.version

    def _trim(self, now: float) -> None:
        for pid in [p.id for p in self.people.values() if not p.live and now - (p.gone_t or now) > self.gone_keep_s]:
            del self.people[pid]
            self._bump()
        for p in self.people.values():
            while p.samples and p.samples[0][1] < now - self.height_s:
                p.samples.popleft()

    def since(self, version: int, now: float) -> dict[str, Any]:
        """What changed after ``version`` (a negative version: everything kept)."""
        self._trim(max(now, self.last_t))
        people = [p.to_dict(version) for p in self.people.values()
                  if p.changed > version or (p.samples and p.samples[-1][0] > version)]
        return {"room": self.room, "full": version < 0, "now": _r(now, 2), "ids": sorted(self.people), "people": people}


# ------------------------------------------------------------------ alarms
def alarm_from_event(ev: AlarmEvent) -> dict[str, Any]:
    return {"alarm_id": ev.alarm_id, "kind": ev.kind, "room": ev.room, "state": ev.state, "reason": ev.reason,
            "t": ev.t_ns / 1e9, "started": ev.started_ns / 1e9, "track_id": ev.track_id,
            "track_ids": list(ev.track_ids),
            "x": ev.x, "y": ev.y, "z": ev.z, "zone": ev.zone, "camera": ev.camera}


class AlarmsView:
    """The latest state of each alarm, newest first (seeded from the history, then from the bus)."""

    FIELDS = ("alarm_id", "kind", "room", "state", "reason", "t", "started", "track_id", "track_ids", "x", "y", "z", "zone", "camera", "by")

    def __init__(self, keep: int = 50):
        self.keep = keep
        self.alarms: dict[str, dict[str, Any]] = {}
        self.version = 0

    def update(self, alarm: dict[str, Any]) -> bool:
        """Take an alarm's state (an older change than the one held is ignored)."""
        a = {k: alarm.get(k) for k in self.FIELDS}
        old = self.alarms.get(a["alarm_id"])
        if old is not None and (old["t"] or 0) > (a["t"] or 0):
            return False
        if old is not None and a.get("by") is None:
            a["by"] = old.get("by") if old["state"] == a["state"] else None
        self.alarms[a["alarm_id"]] = a
        if len(self.alarms) > self.keep:  # forget the oldest closed ones first
            order = sorted(self.alarms.values(), key=lambda x: (x["state"] in OPEN_STATES, x["started"] or 0))
            for old in order[: len(self.alarms) - self.keep]:
                del self.alarms[old["alarm_id"]]
        self.version += 1
        return True

    def listing(self) -> list[dict[str, Any]]:
        return sorted(self.alarms.values(), key=lambda a: (a["started"] or 0, a["t"] or 0), reverse=True)


# ------------------------------------------------------------------ health
@dataclass
class ServiceHealth:
    service: str
    instance: str
    expected: bool = False
    ready: bool | None = None
    reasons: list[str] = field(default_factory=list)
    last_status: float | None = None
    alive: bool | None = None  # liveliness token present / gone / never heard of
    alive_changed: float | None = None

    def health(self, now: float, stale_s: float) -> str:
        if self.alive is False:
            return "down"
        if self.last_status is None:
            return "missing" if self.alive is None else "starting"
        if now - self.last_status > stale_s:
            return "silent"
        return "ok" if self.ready else "not-ready"


@dataclass
class CameraHealth:
    room: str
    camera: str
    state: str | None = None
    reason: str = ""
    fps: float | None = None
    last_frame_age_s: float | None = None
    reconnects: int = 0
    last_report: float | None = None

    def health(self, now: float, stale_s: float) -> str:
        if self.last_report is None:
            return "unknown"
        if now - self.last_report > stale_s:
            return "silent"
        return self.state or "unknown"


class HealthView:
    """Every service (from status messages and liveliness) and every camera (from camera states)."""

    def __init__(self, site: Site, stale_s: float = 10.0):
        self.stale_s = stale_s
        self.services: dict[str, ServiceHealth] = {}
        for name, inst in [("alarm", "main"), ("notify", "main"), *(("tracker", r.id) for r in site.rooms),
                           *(("capture", f"{r.id}.{c.id}") for r in site.rooms for c in r.cameras)]:
            self.services[f"{name}/{inst}"] = ServiceHealth(name, inst, expected=True)
        self.cameras = {f"{r.id}/{c.id}": CameraHealth(r.id, c.id) for r in site.rooms for c in r.cameras}
        self.version = 0

    def _service(self, service: str, instance: str) -> ServiceHealth:
        key = f"{service}/{instance}"
        if key not in self.services:
            if len(self.services) > 500:  # a flood of made-up names must not grow without bound
                raise KeyError(key)
            self.services[key] = ServiceHealth(service, instance)
        return self.services[key]

    def status(self, service: str, instance: str, ready: bool, reasons: list, t: float) -> None:
        try:
            s = self._service(service, instance)
        except KeyError:
            return
        s.ready, s.reasons, s.last_status = bool(ready), [str(r)[:300] for r in reasons][:10], t
        if s.alive is None:
            s.alive, s.alive_changed = True, t
        self.version += 1

    def liveliness(self, service: str, instance: str, alive: bool, t: float) -> None:
        try:
            s = self._service(service, instance)
        except KeyError:
            return
        s.alive, s.alive_changed = alive, t
        if not alive:
            s.ready = False
        self.version += 1

    def camera(self, room: str, camera: str, state: str, reason: str, fps: float, last_frame_age_s: float | None,
               reconnects: int, t: float) -> bool:
        c = self.cameras.get(f"{room}/{camera}")
        if c is None:
            return False
        c.state, c.reason, c.fps, c.reconnects, c.last_report = state, str(reason)[:300], fps, reconnects, t
        c.last_frame_age_s = last_frame_age_s
        self.version += 1
        return True

    def snapshot(self, now: float) -> dict[str, Any]:
        def age(t):
            return None if t is None else _r(max(0.0, now - t), 1)

        def num(v):
            return None if v is None or not isinstance(v, (int, float)) or not math.isfinite(v) else _r(v, 2)

        return {
            "now": _r(now, 2),
            "services": [{"service": s.service, "instance": s.instance, "expected": s.expected, "health": s.health(now, self.stale_s),
                          "ready": s.ready, "reasons": s.reasons, "status_age_s": age(s.last_status), "alive": s.alive}
                         for s in sorted(self.services.values(), key=lambda s: (s.service, s.instance))],
            "cameras": [{"room": c.room, "camera": c.camera, "health": c.health(now, self.stale_s), "state": c.state,
                         "reason": c.reason, "fps": num(c.fps), "last_frame_age_s": num(c.last_frame_age_s),
                         "reconnects": c.reconnects, "report_age_s": age(c.last_report)}
                        for c in self.cameras.values()],
        }


# --------------------------------------------------------------------- site
@dataclass
class Seen:
    """What one client has been sent: versions per topic, and when it last got the health."""

    rooms: dict[str, int] = field(default_factory=dict)
    alarms: int = -1
    health: int = -1
    health_t: float = -math.inf


class SiteView:
    """Rooms, alarms and health of one site, and the events a client has not seen yet."""

    def __init__(self, site: Site, health_period_s: float = 1.0, **room_kw):
        self.site = site
        self.rooms = {r.id: RoomView(r.id, **room_kw) for r in site.rooms}
        self.alarms = AlarmsView()
        self.health = HealthView(site)
        self.health_period_s = health_period_s

    def changes(self, seen: Seen, now: float) -> list[tuple[str, dict | list]]:
        """(event name, data) for every topic that changed since ``seen``; updates ``seen``."""
        out: list[tuple[str, Any]] = []
        if seen.alarms != self.alarms.version:
            seen.alarms = self.alarms.version
            out.append(("alarms", {"now": _r(now, 2), "alarms": self.alarms.listing()}))
        if seen.health != self.health.version or now - seen.health_t >= self.health_period_s:
            seen.health, seen.health_t = self.health.version, now
            out.append(("health", self.health.snapshot(now)))
        for rid, room in self.rooms.items():
            v = seen.rooms.get(rid, -1)
            if v != room.version:
                out.append(("room", room.since(v, now)))
                seen.rooms[rid] = room.version
        return out
