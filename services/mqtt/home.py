"""What Home Assistant is told, as a pure core: bus facts in, the payload of every state topic out.

No I/O and no clock of its own: the shell feeds it alarm changes, camera states, liveliness,
service statuses and tracks (with their times), and asks :meth:`HomeState.states` for the
payload of every state topic at ``now``; it publishes what differs from what it last sent.

Privacy: a room's people are a count.  Positions come out only when the installer sets
``mqtt.publish_positions``; alarm attributes never carry the person's coordinates.  Nothing here
is an image or a mask, and nothing can be turned into one.
"""
from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any, Iterable

from services.common.config.mqtt import MqttConfig
from services.common.config.site import Site
from services.common.schema import Track
from services.dashboard.view import AlarmsView

from .topics import Topics

ON, OFF, PRESS, NONE = "ON", "OFF", "PRESS", "None"  # "None": Home Assistant's 'unknown' for sensors
ALARM_STATES = ("none", "suspected", "confirmed", "acknowledged")
DELIVERY_STATES = ("none", "sent", "dry-run", "retry", "failed")
PERSON_KINDS = ("fall", "zone", "inactivity")  # camera_offline shows as connectivity and watching instead
OPEN = ("suspected", "confirmed", "acknowledged")
URGENCY = {"confirmed": 0, "suspected": 1, "acknowledged": 2}  # which open alarm a room's state shows
POSITIONS_PERIOD_S = 1.0


def iso(t: float | None) -> str | None:
    """UTC ISO 8601; None for no time (an alarm event without ``started`` carries 0)."""
    return None if not t else datetime.fromtimestamp(t, timezone.utc).isoformat(timespec="seconds")


def _json(obj: Any) -> str:
    """Compact JSON. Attribute objects avoid the names Home Assistant keeps for itself (state, name, icon...)."""
    return json.dumps(obj, separators=(",", ":"), sort_keys=True)


@dataclass
class Seen:
    """A camera or service as last heard of."""

    alive: bool | None = None  # liveliness token present / gone / never heard of
    ready: bool | None = None
    reasons: list[str] = field(default_factory=list)
    state: str | None = None  # cameras: online / offline / reconnecting
    reason: str = ""
    last: float | None = None  # last status or camera report


class HomeState:
    def __init__(self, site: Site, cfg: MqttConfig, started: float):
        self.site, self.cfg, self.started = site, cfg, started
        self.topics = Topics(site, cfg)
        self.alarms = AlarmsView(keep=500)
        self.services: dict[tuple[str, str], Seen] = {}
        self.cameras = {(r.id, c.id): Seen() for r in site.rooms for c in r.cameras}
        self.tracks: dict[str, tuple[float, list[Track]]] = {}
        self.positions: dict[str, tuple[float, str]] = {}  # room -> (time, payload), at most one per POSITIONS_PERIOD_S
        self.acks: dict[str, dict[str, Any]] = {}  # room -> what the last press of its button did
        self.delivery_counts: Counter | None = None
        self.delivery: dict[str, Any] = {"result": "none"}

    # ---------------------------------------------------------------- inputs
    def alarm(self, alarm: dict[str, Any]) -> bool:
        """An alarm's latest state (from a bus event or the alarm service's history); older ones are ignored."""
        return self.alarms.update(alarm)

    def _service(self, service: str, instance: str) -> Seen:
        key = (service, instance)
        if key not in self.services:
            if len(self.services) > 500:  # a flood of made-up names must not grow without bound
                raise KeyError(key)
            self.services[key] = Seen()
        return self.services[key]

    def alive(self, service: str, instance: str, alive: bool) -> None:
        try:
            self._service(service, instance).alive = alive
        except KeyError:
            pass

    def status(self, service: str, instance: str, ready: bool, reasons: list, details: dict, t: float) -> None:
        try:
            s = self._service(service, instance)
        except KeyError:
            return
        s.ready, s.reasons, s.last = bool(ready), [str(r)[:300] for r in reasons][:10], t
        if service == "notify":
            self._deliveries(details, t)

    def _deliveries(self, details: dict, t: float) -> None:
        """notify's status counts its attempts by channel/outcome: the one that grew is the latest."""
        attempts = (details.get("notify") or {}).get("attempts") if isinstance(details, dict) else None
        if not isinstance(attempts, dict):
            return
        counts = Counter({str(k): int(v) for k, v in attempts.items() if isinstance(v, int) and "/" in str(k)})
        if self.delivery_counts is not None:
            grown = [k for k in counts if counts[k] > self.delivery_counts.get(k, 0)]
            if grown:
                # several in one status period: a failure outranks a retry outranks a success
                rank = {"failed": 0, "retry": 1, "sent": 2, "dry-run": 3}
                key = min(grown, key=lambda k: rank.get(k.split("/", 1)[1], 9))
                channel, outcome = key.split("/", 1)
                self.delivery = {"result": outcome if outcome in DELIVERY_STATES else "none", "channel": channel, "at": iso(t)}
        self.delivery_counts = counts

    def camera(self, room: str, camera: str, state: str, reason: str, t: float) -> bool:
        c = self.cameras.get((room, camera))
        if c is None:
            return False
        c.state, c.reason, c.last = state, str(reason)[:300], t
        return True

    def observe(self, room: str, t: float, tracks: list[Track]) -> bool:
        """One tracker iteration of ``room`` (its live tracks)."""
        if room not in self.site_rooms:
            return False
        last = self.tracks.get(room)
        if last is not None and t < last[0]:
            return True  # out of order: the newer one stands
        self.tracks[room] = (t, list(tracks))
        if self.cfg.publish_positions:
            kept = self.positions.get(room)
            if kept is None or t >= kept[0] + POSITIONS_PERIOD_S or len(tracks) != len(json.loads(kept[1])["people"]):
                people = [{"id": tr.id, "x": round(float(tr.x), 2), "y": round(float(tr.y), 2), "z": round(float(tr.z), 2)}
                          for tr in tracks]
                self.positions[room] = (t, _json({"people": people}))
        return True

    def acknowledged(self, room: str, result: dict[str, Any]) -> None:
        self.acks[room] = result

    @property
    def site_rooms(self) -> set[str]:
        return {r.id for r in self.site.rooms}

    # ------------------------------------------------------------- queries
    def open_alarms(self, room: str | None = None, kinds: Iterable[str] = PERSON_KINDS) -> list[dict[str, Any]]:
        kinds = tuple(kinds)
        return [a for a in self.alarms.listing()
                if a["state"] in OPEN and a["kind"] in kinds and (room is None or a["room"] == room)]

    def to_acknowledge(self, room: str) -> list[str]:
        """The alarms the room's Acknowledge button acknowledges: its confirmed ones nobody answered yet.

        Not a suspected one: acknowledged, it is never confirmed, so nobody is told, and Home Assistant
        does not say who pressed (a broker lets many devices publish; an automation may press it)."""
        return [a["alarm_id"] for a in self.open_alarms(room) if a["state"] == "confirmed"]

    def service_online(self, service: str, instance: str, now: float) -> bool:
        s = self.services.get((service, instance))
        if s is None or s.alive is False:
            return False
        return s.alive is True or (s.last is not None and now - s.last <= self.cfg.stale_s)

    def _age(self, last: float | None, now: float) -> float:
        return now - (last if last is not None else self.started)

    def camera_problem(self, room: str, camera: str, now: float) -> str | None:
        c = self.cameras[(room, camera)]
        capture = self.services.get(("capture", f"{room}.{camera}"))
        if capture is not None and capture.alive is False:
            return f"camera {camera}: its capture service is not running"
        age = self._age(c.last, now)
        if age > self.cfg.stale_s:
            return f"camera {camera}: " + ("no report yet" if c.last is None else f"silent for {age:.0f} s")
        if c.last is not None and c.state != "online":
            return f"camera {camera}: {c.state}" + (f" ({c.reason})" if c.reason else "")
        return None

    def _down(self, service: str, instance: str, now: float) -> bool:
        """Not running; one never heard of counts only once the bridge has run ``stale_s`` (it may still be starting)."""
        if (service, instance) not in self.services and now - self.started <= self.cfg.stale_s:
            return False
        return not self.service_online(service, instance, now)

    def room_problems(self, room: str, now: float, bus_reason: str | None) -> list[str]:
        out = []
        if bus_reason:
            out.append(f"the bridge itself: {bus_reason}")
        alarm = self.services.get(("alarm", "main"))
        if self._down("alarm", "main", now):
            out.append("the alarm service is not running")
        elif alarm is not None and alarm.ready is False:
            out.append(f"the alarm service is not ready ({'; '.join(alarm.reasons) or 'no reason given'})")
        tracker = self.services.get(("tracker", room))
        if self._down("tracker", room, now):
            out.append(f"tracker {room}: not running")
        elif tracker is not None:  # None: not heard of yet, the bridge is starting
            if tracker.ready is False:
                out.append(f"tracker {room}: not ready ({'; '.join(tracker.reasons) or 'no reason given'})")
            age = self._age(self.tracks.get(room, (None,))[0], now)
            if age > self.cfg.stale_s:
                out.append(f"tracker {room}: no tracks for {age:.0f} s")
        for cam in self.site.room(room).cameras:
            p = self.camera_problem(room, cam.id, now)
            if p:
                out.append(p)
        return out

    # -------------------------------------------------------------- output
    def states(self, now: float, bus_reason: str | None = None) -> dict[str, str]:
        """The payload of every state topic (the shell publishes them retained)."""
        t = self.topics
        out: dict[str, str] = {}
        for svc, inst in [("alarm", "main"), ("notify", "main"), *(("tracker", r.id) for r in self.site.rooms)]:
            out[t.service(svc, inst)] = "online" if self.service_online(svc, inst, now) else "offline"
        person = self.open_alarms()  # one pass over the alarms, then per room
        for room in self.site.rooms:
            r = room.id
            mine = [a for a in person if a["room"] == r]
            out[t.room(r, "fall")] = ON if any(a["kind"] == "fall" for a in mine) else OFF
            top = min(mine, key=lambda a: (URGENCY[a["state"]], -(a["started"] or 0.0))) if mine else None
            out[t.room(r, "alarm")] = top["state"] if top else "none"
            out[t.room(r, "alarm/since")] = (iso(top["started"]) or NONE) if top else NONE
            out[t.room(r, "alarm/attributes")] = _json(self._alarm_attributes(top, len(mine)))
            seen = self.tracks.get(r)
            fresh = seen is not None and now - seen[0] <= self.cfg.stale_s
            out[t.room(r, "people")] = str(len(seen[1])) if fresh else NONE
            if self.cfg.publish_positions:
                out[t.room(r, "people/positions")] = self.positions[r][1] if fresh and r in self.positions else _json({"people": []})
            problems = self.room_problems(r, now, bus_reason)
            out[t.room(r, "watching")] = ON if problems else OFF
            out[t.room(r, "watching/attributes")] = _json({"problems": problems})
            if r in self.acks:
                out[t.room(r, "ack/result")] = _json(self.acks[r])
            for cam in room.cameras:
                c = self.cameras[(r, cam.id)]
                problem = self.camera_problem(r, cam.id, now)
                connected = c.last is not None and problem is None  # never heard of: not connected (yet)
                out[t.camera(r, cam.id)] = ON if connected else OFF
                out[t.camera(r, cam.id) + "/attributes"] = _json({"camera_state": c.state or "unknown", "reason": c.reason, "problem": problem})
        inactive = [a for a in person if a["kind"] == "inactivity"]
        out[t.site_topic("inactivity")] = ON if inactive else OFF
        out[t.site_topic("inactivity/attributes")] = _json(
            {"rooms": sorted({a["room"] for a in inactive}),
             "alarms": [{"alarm_id": a["alarm_id"], "room": a["room"], "state": a["state"], "since": iso(a["started"])} for a in inactive]})
        out[t.site_topic("notify")] = self.delivery["result"]
        out[t.site_topic("notify/attributes")] = _json({k: v for k, v in self.delivery.items() if k != "result"})
        return out

    @staticmethod
    def _alarm_attributes(a: dict[str, Any] | None, n_open: int) -> dict[str, Any]:
        if a is None:
            return {"open_alarms": 0}
        # deliberately no x / y / z / track id: where the person is stays in the box
        return {"alarm_id": a["alarm_id"], "kind": a["kind"], "alarm_state": a["state"], "reason": a["reason"],
                "started": iso(a["started"]), "changed": iso(a["t"]), "by": a.get("by"), "zone": a.get("zone"),
                "open_alarms": n_open}
