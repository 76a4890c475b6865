"""The room-watch rule: when a room cannot be watched, that is an alarm of its own.

A room is *not watched* while
- every camera of it reports offline or reconnecting (or none has reported since the alarm
  service started) for longer than ``rules.camera_offline.after_s``;
- its tracker sent no tracks for ``reliability.watching.tracker_silent_s`` (60 s) although a
  camera of the room is online (the tracker is dead or stuck);
- the alarm store cannot write (every room: what happens is published and notified, but a
  restart would forget it).
Then one ``not_watching`` alarm is raised for the room (``confirmed`` at once, with the causes
as its reason: notify sends "eldercare is not watching Living room since 14:02: <why>" through
the normal escalation) and ``resolved`` when every cause is gone (notify: "watching again").

:class:`RoomWatch` is pure: the service feeds it what it sees, with the time, and stores and
publishes the :class:`AlarmChange` s it returns like any other alarm change.
:class:`Heartbeat` is the dead man's switch: a GET to a configured URL every minute while every
room is watched, so that a box that loses power or dies whole is noticed from outside.
"""
from __future__ import annotations

import logging
import urllib.error
import urllib.request
from dataclasses import dataclass, field

from services.common.config.site import Site

from .lifecycle import AlarmChange, TransitionError, new_alarm_id

log = logging.getLogger(__name__)
KIND = "not_watching"
WATCHED_STATES = ("online",)


@dataclass
class _Room:
    id: str
    cameras: dict[str, str]  # camera -> last reported state ("unknown" until it reports)
    all_down_since: float
    last_tracks: float
    alarm: AlarmChange | None = None  # the open not_watching alarm's latest change
    causes: list[str] = field(default_factory=list)


class RoomWatch:
    def __init__(self, site: Site, now: float, next_seq: int = 0):
        self.offline_after_s = site.rules.camera_offline.after_s
        self.tracker_silent_s = site.reliability.watching.tracker_silent_s
        self.rooms = {r.id: _Room(r.id, {c.id: "unknown" for c in r.cameras}, now, now) for r in site.rooms}
        self.store_error: str | None = None
        self._seq = next_seq

    # ------------------------------------------------------------ inputs
    def restore(self, open_alarms: list[AlarmChange]) -> None:
        """Open not_watching alarms from before a restart: resolved later when the room is watched."""
        for c in open_alarms:
            if c.kind == KIND and c.room in self.rooms:
                self.rooms[c.room].alarm = c

    def camera_state(self, room: str, camera: str, t: float, state: str) -> None:
        r = self.rooms.get(room)
        if r is None or camera not in r.cameras:
            return
        was_up = any(s in WATCHED_STATES for s in r.cameras.values())
        r.cameras[camera] = state
        if was_up and not any(s in WATCHED_STATES for s in r.cameras.values()):
            r.all_down_since = t

    def tracks(self, room: str, t: float) -> None:
        r = self.rooms.get(room)
        if r is not None:
            r.last_tracks = max(r.last_tracks, t)

    def store(self, error: str | None) -> None:
        self.store_error = error

    # ----------------------------------------------------------- the rule
    def causes(self, room: str, now: float) -> list[str]:
        r = self.rooms[room]
        out = []
        up = [c for c, s in r.cameras.items() if s in WATCHED_STATES]
        if not up and now - r.all_down_since >= self.offline_after_s:
            states = ", ".join(f"{c} {s}" for c, s in sorted(r.cameras.items()))
            out.append(f"no camera online ({states})")
        if up and now - max(r.last_tracks, r.all_down_since) >= self.tracker_silent_s:
            out.append(f"its tracker sent nothing for {now - r.last_tracks:.0f} s")
        if self.store_error:
            out.append(f"alarms cannot be stored ({self.store_error}); they are still sent")
        return out

    def tick(self, now: float) -> list[AlarmChange]:
        out = []
        for r in self.rooms.values():
            causes = self.causes(r.id, now)
            r.causes = causes
            if causes and r.alarm is None:
                self._seq += 1
                aid = new_alarm_id(KIND, r.id, now, self._seq)
                r.alarm = AlarmChange(alarm_id=aid, kind=KIND, state="confirmed", room=r.id, started=now, t=now,
                                      reason="; ".join(causes))
                log.error("room %s is NOT WATCHED: %s", r.id, r.alarm.reason)
                out.append(r.alarm)
            elif not causes and r.alarm is not None:
                done = AlarmChange(**{**r.alarm.facts(), "state": "resolved", "reason": "watched again"}, t=now)
                log.warning("room %s is watched again (not watched since %s)", r.id, r.alarm.started)
                r.alarm = None
                out.append(done)
        return out

    def act(self, alarm_id: str, action: str, t: float, by: str) -> AlarmChange:
        """A person acknowledges (it stays open until the room is watched again) or resolves
        (only once the room is watched: it resolves itself then anyway)."""
        r = next((r for r in self.rooms.values() if r.alarm is not None and r.alarm.alarm_id == alarm_id), None)
        if r is None:
            raise KeyError(alarm_id)
        a = r.alarm
        if action == "acknowledge":
            if a.state != "confirmed":
                raise TransitionError(f"alarm {alarm_id} is {a.state}; it cannot become acknowledged")
            r.alarm = AlarmChange(**{**a.facts(), "state": "acknowledged", "reason": f"acknowledged by {by}"}, t=t, by=by)
            return r.alarm
        if r.causes:
            raise TransitionError(f"room {r.id} is still not watched ({'; '.join(r.causes)}); "
                                  "the alarm resolves itself when it is")
        r.alarm = None
        return AlarmChange(**{**a.facts(), "state": "resolved", "reason": f"resolved by {by}"}, t=t, by=by)

    def owns(self, alarm_id: str) -> bool:
        return any(r.alarm is not None and r.alarm.alarm_id == alarm_id for r in self.rooms.values())

    def all_watched(self) -> bool:
        return all(not r.causes and r.alarm is None for r in self.rooms.values())

    def status(self) -> dict:
        return {r.id: {"watched": not r.causes, "causes": r.causes, "alarm": r.alarm.alarm_id if r.alarm else None,
                       "cameras": dict(r.cameras)} for r in self.rooms.values()}


class Heartbeat:
    """GET ``url`` every ``period_s`` while every room is watched (a push monitor's URL)."""

    def __init__(self, url: str | None, period_s: float, timeout_s: float):
        self.url, self.period_s, self.timeout_s = url, period_s, timeout_s
        self.next_at = 0.0
        self.sent = 0
        self.failed = 0
        self.last_error: str | None = None

    def due(self, now: float) -> bool:
        return self.url is not None and now >= self.next_at

    def send(self, now: float) -> bool:
        self.next_at = now + self.period_s
        try:
            with urllib.request.urlopen(self.url, timeout=self.timeout_s) as resp:  # noqa: S310 - an operator's URL
                resp.read(1024)
            self.sent += 1
            self.last_error = None
            return True
        except (OSError, ValueError) as exc:
            self.failed += 1
            self.last_error = f"{type(exc).__name__}: {getattr(exc, 'reason', exc)}"
            log.warning("heartbeat to the monitor failed: %s", self.last_error)
            return False
