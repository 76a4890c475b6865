"""The alarm core: tracks, camera states and the clock in; alarm changes out.

Pure and synchronous: no I/O, no threads, no wall clock (``t`` is passed in: epoch seconds in the
service, scenario seconds in ``eldercare replay``). The service shell stores each returned
change before it publishes it; :meth:`AlarmEngine.restore` takes the open alarms back after a
restart. See docs/ALARMS.md for the rules.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable

from services.common.config.site import Site
from services.common.schema import Track

from .lifecycle import Alarm, AlarmChange, new_alarm_id
from .rules import FallDetector, ZoneMap
from .windows import TimeWindow


# a track that carries a fall alarm on must have been reported this recently (the tracker reports
# every iteration; a race merged into another one just stops being reported)
HEIR_FRESH_S = 1.0


DOOR_LEFT_S = 2.0  # a suspected fall whose track is lost in a door zone this soon after it went low: the person left


@dataclass
class TrackWatch:
    """What the engine follows about one live track."""

    track_id: int
    detector: FallDetector
    last_t: float
    age_s: float = 0.0  # how long the track has been followed: the tracker's age, or since the engine first saw it
    fall: str | None = None  # id of the open fall alarm it carries
    merged: str | None = None  # id of the open fall alarm it is a second track of (the same lying person)
    handled: bool = False  # a carer closed this low episode's alarm: raise no new one until the person is up
    rest_in_episode: bool = False  # this low episode began in a rest zone
    zone_since: dict[str, float] = field(default_factory=dict)  # risky zone -> inside (in its window) since
    zone_alarm: dict[str, str] = field(default_factory=dict)  # risky zone -> open alarm id
    zone_out_since: dict[str, float] = field(default_factory=dict)  # risky zone with an alarm -> seen outside since
    zone_handled: set[str] = field(default_factory=set)  # closed by a carer while still inside


@dataclass
class RoomState:
    zones: ZoneMap
    floor: float
    watches: dict[int, TrackWatch] = field(default_factory=dict)


@dataclass
class CameraWatch:
    state: str | None = None
    not_online_since: float | None = None
    last_report: float | None = None
    alarm: str | None = None
    handled: bool = False  # a carer closed its alert while it was still down


class AlarmEngine:
    """Fall, zone, inactivity and camera-offline rules for one site."""

    def __init__(self, site: Site):
        self.site = site
        self.rule = site.rules.fall
        self.rooms = {r.id: RoomState(ZoneMap(r.zones, site.timezone), site.floor_height(r.id)) for r in site.rooms}
        self.alarms: dict[str, Alarm] = {}  # the open ones
        self.cameras = {(r.id, c.id): CameraWatch() for r in site.rooms for c in r.cameras}
        self.daytime = TimeWindow.parse(site.rules.inactivity.daytime, site.timezone)
        self.last_seen: tuple[str, float] | None = None  # (room, t) where somebody was last seen
        self.inactivity_alarm: str | None = None
        self.cameras_expected_since: float | None = None  # see expect_camera_reports
        self.dropped_samples = 0  # samples older than their track's last one
        self._seq = 0

    # ------------------------------------------------------------------ inputs
    def observe(self, room: str, t: float, tracks: list[Track], lost: list[Track]) -> list[AlarmChange]:
        """One tracker iteration of ``room`` at time ``t``: its live tracks and those that died in it."""
        rs = self._room(room)
        out: list[AlarmChange] = []
        if tracks:
            self.last_seen = (room, t)
            if self.inactivity_alarm:
                out.append(self._close(self.inactivity_alarm, t, "resolved", f"somebody seen in {room}"))
        for tr in tracks:
            out += self._sample(rs, room, t, tr)
        for tr in lost:
            if tr.merged_into is not None and self._merged(rs, tr):
                continue
            w = rs.watches.get(tr.id)
            if w is None:  # died before we saw it alive: its last state is its only sample
                out += self._sample(rs, room, t, tr)
                w = rs.watches[tr.id]
            elif w.detector.update(t, tr.x, tr.y, tr.z):
                w.last_t = t
            out += self._lose(rs, room, t, w, died=True)
        out += self._room_timers(rs, room, t)
        return out

    def camera_state(self, room: str, camera: str, t: float, state: str) -> list[AlarmChange]:
        """A camera's state as reported by its capture service (online / offline / reconnecting)."""
        self._room(room)
        cw = self.cameras.get((room, camera))
        if cw is None:
            raise KeyError(f"no camera {camera!r} in room {room!r} of site {self.site.site!r}")
        cw.last_report, cw.state = t, state
        if state != "online":
            cw.not_online_since = t if cw.not_online_since is None else cw.not_online_since
            return []
        cw.not_online_since, cw.handled = None, False
        return [self._close(cw.alarm, t, "resolved", f"camera {camera} back online")] if cw.alarm else []

    def expect_camera_reports(self, since: float) -> None:
        """Every configured camera should report its state from ``since`` on (the service says so at start).

        Without this call (a replay, a test) a camera counts as silent only after it has reported once.
        """
        self.cameras_expected_since = since

    def tick(self, t: float) -> list[AlarmChange]:
        """Time-driven transitions: fall dwell elapsed, tracks gone silent, inactivity, cameras offline."""
        out: list[AlarmChange] = []
        for room, rs in self.rooms.items():
            out += self._room_timers(rs, room, t)
        out += self._inactivity(t)
        out += self._cameras(t)
        return out

    def ack(self, alarm_id: str, t: float, by: str) -> AlarmChange:
        """A person answered. KeyError: not an open alarm; TransitionError: not allowed from its state."""
        return self._get(alarm_id).change(t, "acknowledged", f"acknowledged by {by}", by)

    def resolve(self, alarm_id: str, t: float, by: str) -> AlarmChange:
        """A carer closed the alarm."""
        self._get(alarm_id)
        return self._close(alarm_id, t, "resolved", f"resolved by {by}", by, handled=True)

    def open_alarms(self) -> list[Alarm]:
        return sorted(self.alarms.values(), key=lambda a: (a.started, a.alarm_id))

    def restore(self, latest: Iterable[AlarmChange], next_seq: int = 0) -> None:
        """Take back open alarms (the latest change of each) after a restart.

        Fall alarms come back as if their track had just been lost: the dwell goes on, the
        track is linked again when its id reappears, or adopted by a new track born nearby.
        """
        self._seq = max(self._seq, next_seq)
        for c in latest:
            a = Alarm.from_change(c)
            if not a.open or c.room not in self.rooms:
                continue
            self.alarms[a.alarm_id] = a
            if a.kind == "fall":
                a.lost_at = c.t
            elif a.kind == "camera_offline" and (a.room, a.camera) in self.cameras:
                self.cameras[(a.room, a.camera)].alarm = a.alarm_id
            elif a.kind == "inactivity":
                self.inactivity_alarm = a.alarm_id

    # ------------------------------------------------------------------- falls
    def _sample(self, rs: RoomState, room: str, t: float, tr: Track) -> list[AlarmChange]:
        out: list[AlarmChange] = []
        w = rs.watches.get(tr.id)
        if w is None:
            w = rs.watches[tr.id] = TrackWatch(tr.id, FallDetector(self.rule, rs.floor), t, age_s=float(tr.age_s))
            self._link(room, t, w, tr)
        if not w.detector.update(t, tr.x, tr.y, tr.z):
            self.dropped_samples += 1
            return out
        w.age_s = max(float(tr.age_s), w.age_s + max(0.0, t - w.last_t))
        w.last_t = t
        det = w.detector
        x, y, _ = det.position
        alarm = self.alarms.get(w.fall) if w.fall else None
        if w.merged and w.merged not in self.alarms:
            w.merged = None
        if alarm is not None:
            alarm.x, alarm.y, alarm.z = det.where
            withdrawn = det.withdrawn and alarm.state == "suspected"
            if (withdrawn or det.up_for(t) >= self.rule.getup_s) and not self._hand_over(rs, t, w, alarm):
                if withdrawn:
                    out.append(self._close(alarm.alarm_id, t, "cancelled", "the fast descent did not end on the floor"))
                else:
                    state = "cancelled" if alarm.state == "suspected" else "resolved"
                    out.append(self._close(alarm.alarm_id, t, state, f"up again for {self.rule.getup_s:g} s"))
        elif not det.low:
            w.handled = w.rest_in_episode = False
            w.merged = None
        elif not w.handled and not w.merged:
            near = self._nearby_fall(room, x, y, self.rule.merge_radius_m)
            if near is not None and near.lost_at is not None:  # the lost person's track again
                near.track_id, near.lost_at, w.fall = w.track_id, None, near.alarm_id
            elif near is not None:
                w.merged = near.alarm_id  # a second track on the same person: one incident, one alarm
            elif rs.zones.rest_zone(x, y, t):
                w.rest_in_episode = True
            else:
                started = t if w.rest_in_episode else (det.low_since or t)
                out.append(self._open_fall(room, t, w, started, det.low_reason))
        out += self._risky(rs, room, t, w)
        return out

    def _nearby_fall(self, room: str, x: float, y: float, radius: float) -> Alarm | None:
        near = [a for a in self.alarms.values() if a.room == room and a.kind == "fall" and a.x is not None
                and math.dist((a.x, a.y), (x, y)) <= radius]
        return min(near, key=lambda a: math.dist((a.x, a.y), (x, y)), default=None)

    def _hand_over(self, rs: RoomState, t: float, w: TrackWatch, alarm: Alarm) -> bool:
        """The alarm's track is up or gone: does another track still lie there? Then it carries the alarm on.

        Only a track reported within the last ``HEIR_FRESH_S`` counts: one that has gone silent
        (merged into the person who just got up, say) is no evidence that anybody still lies there.
        """
        fresh = min(HEIR_FRESH_S, self.rule.track_timeout_s)
        heirs = [o for o in rs.watches.values() if o is not w and o.fall is None and o.detector.low
                 and t - o.last_t <= fresh
                 and math.dist(o.detector.position[:2], (alarm.x, alarm.y)) <= self.rule.merge_radius_m]
        if not heirs:
            return False
        heir = min(heirs, key=lambda o: math.dist(o.detector.position[:2], (alarm.x, alarm.y)))
        heir.fall, heir.merged, w.fall = alarm.alarm_id, None, None
        alarm.track_id, alarm.lost_at = heir.track_id, None
        return True

    def _merged(self, rs: RoomState, tr: Track) -> bool:
        """A track merged into another one on the same person: that one carries on what it carried.

        False (the track is then treated as lost, as before) when the one it merged into is not
        known here, or already carries a fall alarm of its own, or is up while the merged track
        still lay there: a standing person (a helper kneeling by the fallen one) whose race
        swallowed the fallen one's must not cancel it. A merged track that had risen itself
        before it merged hands its alarm on (the person it followed got up).
        """
        w, heir = rs.watches.get(tr.id), rs.watches.get(tr.merged_into)
        if heir is None:
            return False
        if w is None:
            return True
        alarm = self.alarms.get(w.fall) if w.fall else None
        if alarm is not None and (heir.fall is not None or (not heir.detector.low and w.detector.recent_z < w.detector.up_level)):
            return False
        rs.watches.pop(tr.id)
        if alarm is not None:
            heir.fall, heir.merged = alarm.alarm_id, None
            alarm.track_id, alarm.lost_at = heir.track_id, None
        elif w.merged and heir.fall is None and heir.merged is None:
            heir.merged = w.merged
        return True

    def _open_fall(self, room: str, t: float, w: TrackWatch, started: float, reason: str, lost: bool = False) -> AlarmChange:
        x, y, z = w.detector.where
        a = self._new("fall", room, t, "suspected", started, reason, track_id=w.track_id, x=x, y=y, z=z)
        a.lost_at = t if lost else None
        w.fall = a.alarm_id
        return a.snapshot(t)

    def _lose(self, rs: RoomState, room: str, t: float, w: TrackWatch, died: bool) -> list[AlarmChange]:
        """A track died (``died``: the tracker said so) or went silent: a person lost near the floor keeps (or gets) a fall alarm."""
        rs.watches.pop(w.track_id, None)
        det = w.detector
        x, y, _ = det.position
        if w.fall and w.fall in self.alarms:
            alarm = self.alarms[w.fall]
            if alarm.state == "suspected" and rs.zones.door(x, y) and t - alarm.started <= DOOR_LEFT_S:
                # a race drops fast as its person passes the doorway and is lost: they left
                return [self._close(alarm.alarm_id, t, "cancelled", "left through the door")]
            if died and alarm.state == "suspected" and w.age_s < self.rule.lost_min_age_s:
                # low within seconds of its birth and dead: a race on a ghost (where someone stood
                # while the background was learnt), nobody; a fallen person is found again.  Not
                # when the tracker goes silent: that says nothing about the person
                return [self._close(alarm.alarm_id, t, "cancelled", "a track of a few seconds, lost: nobody")]
            if not self._hand_over(rs, t, w, alarm):
                alarm.lost_at = t
            return []
        if w.merged or self._nearby_fall(room, x, y, self.rule.merge_radius_m):
            return []
        if not det.near_floor or w.handled or rs.zones.rest_zone(x, y, t):
            return []
        if w.age_s < self.rule.lost_min_age_s and (died or not det.low):
            # born a moment ago and dead, low or not: what would cancel its suspected alarm (above) opens none
            # (cross-3: a race on the ghost of a crossing, published 0.3 s, then unseen until it died); on its
            # way down and silent: a race on a ghost sinks as the ghost heals
            return []
        if not det.low and rs.zones.door(x, y):
            return []  # on its way down in a doorway: a race sinks as the person passes it and leaves
        return [self._open_fall(room, t, w, det.low_since if det.low else t, "track lost near the floor", lost=True)]

    def _link(self, room: str, t: float, w: TrackWatch, tr: Track) -> None:
        """A new track: is it the person of an open alarm whose track was lost?"""
        for a in self.alarms.values():
            if a.room == room and a.track_id == tr.id and a.kind == "zone" and a.zone:
                w.zone_alarm[a.zone] = a.alarm_id
        lost = [a for a in self.alarms.values() if a.room == room and a.kind == "fall" and a.lost_at is not None]
        same = [a for a in lost if a.track_id == tr.id]
        born_after = [a for a in lost if tr.age_s <= t - a.lost_at + 1.0 and t - a.lost_at <= self.rule.lost_track_hold_s
                      and math.dist((a.x or 0.0, a.y or 0.0), (tr.x, tr.y)) <= self.rule.adopt_radius_m]
        pick = same[0] if same else min(born_after, key=lambda a: math.dist((a.x or 0.0, a.y or 0.0), (tr.x, tr.y)), default=None)
        if pick is not None:
            pick.track_id, pick.lost_at = tr.id, None
            w.fall = pick.alarm_id

    def _room_timers(self, rs: RoomState, room: str, t: float) -> list[AlarmChange]:
        out: list[AlarmChange] = []
        for w in [w for w in rs.watches.values() if t - w.last_t > self.rule.track_timeout_s]:
            out += self._lose(rs, room, t, w, died=False)
        for a in [a for a in self.alarms.values() if a.room == room and a.kind == "fall" and a.state == "suspected"]:
            if t - a.started >= self.rule.dwell_s:
                where = " (track lost there)" if a.lost_at is not None else ""
                out.append(a.change(t, "confirmed", f"on the floor for {self.rule.dwell_s:g} s{where}"))
        return out

    # ------------------------------------------------------------- risky zones
    def _risky(self, rs: RoomState, room: str, t: float, w: TrackWatch) -> list[AlarmChange]:
        out: list[AlarmChange] = []
        x, y, z = w.detector.where
        inside = rs.zones.risky_zones(x, y, t)
        for zid in list(w.zone_since):
            if zid not in inside:
                del w.zone_since[zid]
                w.zone_handled.discard(zid)
        for zid in inside - set(w.zone_alarm) - w.zone_handled:
            since = w.zone_since.setdefault(zid, t)
            if t - since >= rs.zones.risky_zone(zid).zone.dwell_s:
                a = self._new("zone", room, t, "confirmed", since, f"in risky zone {zid} for {t - since:.0f} s",
                              track_id=w.track_id, x=x, y=y, z=z, zone=zid)
                w.zone_alarm[zid] = a.alarm_id
                out.append(a.snapshot(t))
        for zid, aid in list(w.zone_alarm.items()):
            if aid not in self.alarms:
                del w.zone_alarm[zid]
            elif rs.zones.risky_zone(zid).contains(x, y):
                w.zone_out_since.pop(zid, None)
            elif t - w.zone_out_since.setdefault(zid, t) >= self.rule.getup_s:
                out.append(self._close(aid, t, "resolved", f"left risky zone {zid}"))
        return out

    # ------------------------------------------------------------- technical
    def _inactivity(self, t: float) -> list[AlarmChange]:
        rule = self.site.rules.inactivity
        if not rule.enabled or self.last_seen is None or self.inactivity_alarm:
            return []
        room, seen = self.last_seen
        if self.daytime.seconds_within(seen, t) < rule.hours * 3600:
            return []
        a = self._new("inactivity", room, t, "confirmed", seen, f"nobody seen for {rule.hours:g} daytime hours (last in {room})")
        self.inactivity_alarm = a.alarm_id
        return [a.snapshot(t)]

    def _cameras(self, t: float) -> list[AlarmChange]:
        after = self.site.rules.camera_offline.after_s
        out: list[AlarmChange] = []
        for (room, camera), cw in self.cameras.items():
            if cw.alarm or cw.handled:
                continue
            heard = cw.last_report if cw.last_report is not None else self.cameras_expected_since
            if cw.not_online_since is not None and t - cw.not_online_since >= after:
                since, reason = cw.not_online_since, f"camera {camera} {cw.state} for {t - cw.not_online_since:.0f} s"
            elif heard is not None and t - heard >= after:
                since, reason = heard, f"no state report from camera {camera} for {t - heard:.0f} s"
            else:
                continue
            a = self._new("camera_offline", room, t, "confirmed", since, reason, camera=camera)
            cw.alarm = a.alarm_id
            out.append(a.snapshot(t))
        return out

    # ----------------------------------------------------------------- helpers
    def _room(self, room: str) -> RoomState:
        rs = self.rooms.get(room)
        if rs is None:
            raise KeyError(f"no room {room!r} in site {self.site.site!r} (rooms: {', '.join(self.rooms)})")
        return rs

    def _get(self, alarm_id: str) -> Alarm:
        a = self.alarms.get(alarm_id)
        if a is None:
            raise KeyError(f"no open alarm {alarm_id!r}")
        return a

    def _new(self, kind: str, room: str, t: float, state: str, started: float, reason: str, **fields) -> Alarm:
        self._seq += 1
        a = Alarm(alarm_id=new_alarm_id(kind, room, t, self._seq), kind=kind, room=room, state=state, started=started, reason=reason, **fields)
        self.alarms[a.alarm_id] = a
        return a

    def _close(self, alarm_id: str, t: float, state: str, reason: str, by: str | None = None, handled: bool = False) -> AlarmChange:
        """Resolve or cancel; unlink the alarm from whatever watched it (``handled``: a person closed it)."""
        a = self.alarms.pop(alarm_id)
        change = a.change(t, state, reason, by)
        if a.kind == "inactivity":
            self.inactivity_alarm = None
            if handled:
                self.last_seen = None  # armed again when somebody is seen
        elif a.kind == "camera_offline":
            cw = self.cameras.get((a.room, a.camera))
            if cw is not None:
                cw.alarm, cw.handled = None, handled
        else:
            for w in self.rooms[a.room].watches.values():
                if alarm_id in (w.fall, w.merged):
                    w.fall, w.merged, w.handled = None, None, handled
                for zid, aid in list(w.zone_alarm.items()):
                    if aid == alarm_id:
                        del w.zone_alarm[zid]
                        w.zone_out_since.pop(zid, None)
                        if handled:
                            w.zone_handled.add(zid)
        return change
