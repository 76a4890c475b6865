"""The alarm core: tracks, camera states and the clock in; alarm changes out.

Pure and synchronous: no I/O, no threads, no wall clock (``t`` is passed in: epoch seconds in the
service, scenario seconds in ``eldercare replay``). The service shell stores each returned
change before it publishes it; :meth:`AlarmEngine.restore` takes the open alarms back after a
restart. See docs/ALARMS.md for the rules.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Iterable

from services.common.config.site import Site
from services.common.schema import Track

from .incidents import Incident
from .lifecycle import Alarm, AlarmChange, new_alarm_id
from .rules import FallDetector, ZoneMap
from .windows import TimeWindow


# a low track is evidence that somebody still lies at a place only if it was reported this recently
# (the tracker reports every iteration; a race merged into another one just stops being reported)
HEIR_FRESH_S = 1.0


DOOR_LEFT_S = 2.0  # a suspected fall whose last track is lost in a door zone this soon after it went low: the person left


@dataclass
class TrackWatch:
    """What the engine follows about one live track."""

    track_id: int
    detector: FallDetector
    last_t: float
    born: float  # when the tracker says it was born (its first sample less its age)
    age_s: float = 0.0  # how long the track has been followed: the tracker's age, or since the engine first saw it
    incident: Incident | None = None  # the low body at a place it is part of
    role: str | None = None  # "body" (low there) or "follower" (taken to be that person, not low)
    visitor: bool = False  # followed elsewhere before its incident began, low there only well after (a helper kneeling)
    zone_since: dict[str, float] = field(default_factory=dict)  # risky zone -> inside (in its window) since
    zone_alarm: dict[str, str] = field(default_factory=dict)  # risky zone -> open alarm id
    zone_out_since: dict[str, float] = field(default_factory=dict)  # risky zone with an alarm -> seen outside since
    zone_handled: set[str] = field(default_factory=set)  # closed by a carer while still inside


@dataclass
class RoomState:
    zones: ZoneMap
    floor: float
    watches: dict[int, TrackWatch] = field(default_factory=dict)
    incidents: list[Incident] = field(default_factory=list)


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
        self.unseen_since_start = False  # last_seen is the service's start, not a sighting (watch_from_start)
        self.inactivity_alarm: str | None = None
        self.cameras_expected_since: float | None = None  # see expect_camera_reports
        self.deaf_until: float | None = None  # see deaf
        self.dropped_samples = 0  # samples older than their track's last one
        self._seq = 0
        self._seq_incident = 0

    # ------------------------------------------------------------------ inputs
    def observe(self, room: str, t: float, tracks: list[Track], lost: list[Track]) -> list[AlarmChange]:
        """One tracker iteration of ``room`` at time ``t``: its live tracks and those that died in it."""
        rs = self._room(room)
        out: list[AlarmChange] = []
        if tracks:
            self.last_seen, self.unseen_since_start = (room, t), False
            if self.inactivity_alarm:
                out.append(self._close(self.inactivity_alarm, t, "resolved", f"somebody seen in {room}"))
        for tr in tracks:
            out += self._sample(rs, room, t, tr)
        for tr in lost:
            w = rs.watches.get(tr.id)
            if w is None:  # died before we saw it alive: its last state is its only sample
                out += self._sample(rs, room, t, tr)
                w = rs.watches[tr.id]
            elif w.detector.update(t, tr.x, tr.y, tr.z):
                w.last_t = t
            heir = rs.watches.get(tr.merged_into) if tr.merged_into is not None else None
            out += self._lose(rs, room, t, w, died=True, heir=heir)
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

    def watch_from_start(self, t: float) -> None:
        """The service starts at ``t``: inactivity is counted from now as if somebody had just been seen.

        Someone who lies still from before a restart (a power cut, an update) is in every camera's
        first background: no track will ever show them. Without this the inactivity rule would
        wait for a first sighting that never comes; with it, nobody seen for the rule's daytime
        hours since the start raises the alert (in the site's first room, which the reason names
        as a guess). A replay or a test that does not call it keeps "not before anybody was seen".
        """
        if self.last_seen is None and self.rooms:
            self.last_seen, self.unseen_since_start = (next(iter(self.rooms)), t), True

    def deaf(self, t: float) -> None:
        """The service hears nothing on the bus at ``t`` (no router): a camera's silence counts only
        from when it can hear again. A router outage is not every camera going offline; the room
        watch (services/alarm/watching.py) reports the rooms not watched meanwhile."""
        self.deaf_until = t if self.deaf_until is None else max(self.deaf_until, t)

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

    def restore(self, latest: Iterable[AlarmChange], next_seq: int = 0, now: float | None = None) -> None:
        """Take back open alarms (the latest change of each) after a restart.

        Times after ``now`` (a clock ahead in the run that stored them: it did not follow a step of the
        wall clock back) are taken as ``now``: a dwell counted from the future would not end for as long.

        A fall alarm comes back as its place with no track on it, as if its last track had just
        been lost: the dwell goes on from when the person reached the floor; a track whose id it
        followed, a low track at the place, or a new track born next to it carries it on.
        """
        self._seq = max(self._seq, next_seq)
        for c in latest:
            if now is not None and (c.t > now or c.started > now):
                c = replace(c, t=min(c.t, now), started=min(c.started, now))
            a = Alarm.from_change(c)
            if not a.open or c.room not in self.rooms:
                continue
            self.alarms[a.alarm_id] = a
            if a.kind == "fall":
                ids = list(a.track_ids) or ([a.track_id] if a.track_id is not None else [])
                inc = self._incident(c.room, c.t, a.x or 0.0, a.y or 0.0, a.z or 0.0, a.started, math.inf)
                inc.track_ids, inc.alarm, inc.lost_at = ids, a.alarm_id, c.t
            elif a.kind == "camera_offline" and (a.room, a.camera) in self.cameras:
                self.cameras[(a.room, a.camera)].alarm = a.alarm_id
            elif a.kind == "inactivity":
                self.inactivity_alarm = a.alarm_id

    # ------------------------------------------------------------------- falls
    def _sample(self, rs: RoomState, room: str, t: float, tr: Track) -> list[AlarmChange]:
        w = rs.watches.get(tr.id)
        if w is None:
            w = rs.watches[tr.id] = TrackWatch(tr.id, FallDetector(self.rule, rs.floor), t, born=t - float(tr.age_s),
                                               age_s=float(tr.age_s))
            self._link(rs, room, t, w, tr)
        if not w.detector.update(t, tr.x, tr.y, tr.z):
            self.dropped_samples += 1
            return []
        w.age_s = max(float(tr.age_s), w.age_s + max(0.0, t - w.last_t))
        w.last_t = t
        return self._fall(rs, room, t, w) + self._risky(rs, room, t, w)

    def _fall(self, rs: RoomState, room: str, t: float, w: TrackWatch) -> list[AlarmChange]:
        """One sample of one track, read for the fall rule: a low body joins (or makes) the incident at its place."""
        det = w.detector
        inc = w.incident
        if det.low:
            if w.role != "body":
                inc = inc or self._at_place(rs, *det.position[:2])
                if inc is None:
                    inc = self._incident(room, t, *det.where, started=det.low_since if det.low_since is not None else t,
                                         evidence_s=w.age_s)
                self._attach(rs, inc, w)
            if det.recent_z < det.up_level:  # seen low now (the detector stays low for getup_s after a rise)
                inc.last_low_t = t
                inc.evidence_s = max(inc.evidence_s, w.age_s, t - inc.started)
                if inc.main == w.track_id:  # the place is where its main track sees the body
                    inc.x, inc.y, inc.z = det.where
                    self._follow(inc)
            return self._raise(rs, room, t, inc, w)
        if w.role == "body":  # up again for getup_s, or its fast descent was withdrawn
            return self._left(rs, t, inc, w, withdrawn=det.withdrawn)
        if w.role == "follower" and det.up_for(t) >= self.rule.getup_s:
            return self._left(rs, t, inc, w, withdrawn=False)
        return []

    def _raise(self, rs: RoomState, room: str, t: float, inc: Incident, w: TrackWatch) -> list[AlarmChange]:
        """A low body at the place: raise its alarm unless it has one, a carer closed it, or it lies where resting is normal."""
        if inc.alarm is not None or inc.handled:
            return []
        x, y, _ = w.detector.position
        if rs.zones.rest_zone(x, y, t):
            inc.rest = True
            return []
        started = t if inc.rest else inc.started  # rolled off the bed: the dwell counts from leaving the zone
        inc.rest = False
        return [self._open_fall(room, t, inc, started, w.detector.low_reason)]

    def _left(self, rs: RoomState, t: float, inc: Incident, w: TrackWatch, withdrawn: bool) -> list[AlarmChange]:
        """A track of the incident rose (or its fast descent was withdrawn): did the person get up?

        Not while another low track there was reported within ``HEIR_FRESH_S``: somebody still
        lies there. Not when the one that rose is a visitor (someone who came and knelt by the
        body): the place is then left without a track, as if its last one was lost.
        """
        w.incident, w.role = None, None
        bodies = self._bodies(rs, inc)
        fresh = [o for o in bodies if t - o.last_t <= min(HEIR_FRESH_S, self.rule.track_timeout_s) and o.detector.low]
        if fresh:
            self._elect(rs, inc, fresh)
            return []
        if w.visitor and not withdrawn:
            if not bodies:
                inc.lost_at, inc.lost_by_death, inc.main = t, False, None
            return []
        why = "the fast descent did not end on the floor" if withdrawn else f"up again for {self.rule.getup_s:g} s"
        return self._end(rs, inc, t, why)

    def _lose(self, rs: RoomState, room: str, t: float, w: TrackWatch, died: bool, heir: TrackWatch | None = None) -> list[AlarmChange]:
        """A track died (``died``: the tracker said so; ``heir``: the known track it merged into) or went silent."""
        rs.watches.pop(w.track_id, None)
        det = w.detector
        x, y, _ = det.position
        inc, role = w.incident, w.role
        if inc is not None:
            w.incident, w.role = None, None
            if role == "body" and heir is not None and heir.incident is None:
                if heir.detector.low:
                    self._attach(rs, inc, heir)  # the race it merged into lies there too: it carries the body on
                elif det.recent_z >= det.up_level:
                    heir.incident, heir.role = inc, "follower"  # it had risen itself: the person got up into that race
                    inc.follow(heir.track_id)
            bodies = self._bodies(rs, inc)
            if bodies:
                self._elect(rs, inc, bodies)
                return []
            if role != "body" or inc.lost_at is not None:
                return []
            inc.lost_at, inc.lost_by_death, inc.main = t, died, None
            alarm = self.alarms.get(inc.alarm) if inc.alarm else None
            if alarm is not None and alarm.state == "suspected" and rs.zones.door(inc.x, inc.y) and t - alarm.started <= DOOR_LEFT_S:
                # a race drops fast as its person passes the doorway and is lost: they left
                return self._end(rs, inc, t, "left through the door")
            if alarm is None and not inc.handled:
                self._end(rs, inc, t, "")  # lay in a rest zone: nothing to wait for
            return []
        if heir is not None or self._at_place(rs, x, y) is not None:
            return []  # merged into a track that goes on following the person; or lost at a body's place
        if not det.near_floor or rs.zones.rest_zone(x, y, t):
            return []
        if w.age_s < self.rule.lost_min_age_s and (died or not det.low):
            # born a moment ago and dead, low or not (cross-3: a race on the ghost of a crossing, published 0.3 s,
            # then unseen until it died); on its way down and silent: a race on a ghost sinks as the ghost heals
            return []
        if not det.low and rs.zones.door(x, y):
            return []  # on its way down in a doorway: a race sinks as the person passes it and leaves
        inc = self._incident(room, t, *det.where, started=det.low_since if det.low and det.low_since is not None else t,
                             evidence_s=w.age_s)
        inc.follow(w.track_id)
        inc.lost_at, inc.lost_by_death = t, died
        return [self._open_fall(room, t, inc, inc.started, "track lost near the floor")]

    def _link(self, rs: RoomState, room: str, t: float, w: TrackWatch, tr: Track) -> None:
        """A new track: does it carry on an open zone alarm, or is it the person of a place left without a track?

        A track whose id the place followed (after a restart) and that is older than the place's loss
        or next to it (``adopt_radius_m``), or one born since the place was left (within
        ``lost_track_hold_s``) next to it, follows that person: when it stays up, they got up.
        Someone else who was already being tracked walking past does not, nor a young track of that
        id elsewhere (a tracker that restarted gives new ids, see ``services/tracker/service.py``;
        one that gave the same again would have made the carer walking in the fallen person).
        """
        for a in self.alarms.values():  # not one of a risky zone the site no longer has (it is closed by a person)
            if a.room == room and a.track_id == tr.id and a.kind == "zone" and a.zone and rs.zones.risky_zone(a.zone) is not None:
                w.zone_alarm[a.zone] = a.alarm_id
        left = [inc for inc in rs.incidents if inc.lost_at is not None]
        # (born before the place was left, the race that followed the person goes on: the alarm service restarted)
        same = [inc for inc in left if tr.id in inc.track_ids
                and (inc.dist(tr.x, tr.y) <= self.rule.adopt_radius_m or tr.age_s >= t - inc.lost_at + 1.0)]
        born_after = [inc for inc in left if tr.age_s <= t - inc.lost_at + 1.0 and t - inc.lost_at <= self.rule.lost_track_hold_s
                      and inc.dist(tr.x, tr.y) <= self.rule.adopt_radius_m]
        pick = same[0] if same else min(born_after, key=lambda inc: inc.dist(tr.x, tr.y), default=None)
        if pick is not None:
            w.incident, w.role = pick, "follower"
            pick.follow(tr.id)

    def _room_timers(self, rs: RoomState, room: str, t: float) -> list[AlarmChange]:
        out: list[AlarmChange] = []
        for w in [w for w in rs.watches.values() if t - w.last_t > self.rule.track_timeout_s]:
            out += self._lose(rs, room, t, w, died=False)
        for inc in list(rs.incidents):
            phantom = inc.lost_at is not None and inc.lost_by_death and inc.evidence_s < self.rule.lost_min_age_s
            if phantom and t - inc.lost_at >= self.rule.track_timeout_s:
                # a low race of a few seconds died and no low body has been seen there since: a race on
                # a ghost (where someone stood while the background was learnt), nobody.  A fallen person
                # is found again at the place, and the incident goes on
                out += self._end(rs, inc, t, "a track of a few seconds, lost: nobody")
                continue
            if inc.alarm is None:
                if inc.lost_at is not None and t - inc.last_low_t > self.rule.lost_track_hold_s:
                    self._end(rs, inc, t, "")  # a closed incident left long ago: forget the place
                continue
            a = self.alarms.get(inc.alarm)
            if a is not None and a.state == "suspected" and not phantom and t - a.started >= self.rule.dwell_s:
                where = " (track lost there)" if inc.lost_at is not None else ""
                out.append(a.change(t, "confirmed", f"on the floor for {self.rule.dwell_s:g} s{where}"))
        return out

    # incident helpers
    def _incident(self, room: str, t: float, x: float, y: float, z: float, started: float, evidence_s: float) -> Incident:
        self._seq_incident += 1
        inc = Incident(self._seq_incident, room, x, y, z, started=started, last_low_t=t, evidence_s=evidence_s)
        self.rooms[room].incidents.append(inc)
        return inc

    def _at_place(self, rs: RoomState, x: float, y: float) -> Incident | None:
        """The incident whose place is within ``merge_radius_m`` of (x, y): the same lying body."""
        near = [inc for inc in rs.incidents if inc.dist(x, y) <= self.rule.merge_radius_m]
        return min(near, key=lambda inc: inc.dist(x, y), default=None)

    def _attach(self, rs: RoomState, inc: Incident, w: TrackWatch) -> None:
        """``w`` is low at the incident's place: one more track on the body."""
        low_since = w.detector.low_since if w.detector.low_since is not None else w.last_t
        w.visitor = (w.track_id not in inc.track_ids and w.born < inc.started
                     and low_since > inc.started + self.rule.visitor_after_s)
        w.incident, w.role = inc, "body"
        inc.follow(w.track_id)
        inc.lost_at, inc.lost_by_death = None, False
        self._elect(rs, inc)

    def _bodies(self, rs: RoomState, inc: Incident) -> list[TrackWatch]:
        return [o for o in rs.watches.values() if o.incident is inc and o.role == "body"]

    def _elect(self, rs: RoomState, inc: Incident, bodies: list[TrackWatch] | None = None) -> None:
        """The main track of a place, whose position is the place: the one followed longest among
        the tracks on the body, a visitor's (someone who came to it) only when there is no other."""
        bodies = self._bodies(rs, inc) if bodies is None else bodies
        if not bodies:
            return
        main = max(bodies, key=lambda o: (not o.visitor, o.age_s))
        current = rs.watches.get(inc.main) if inc.main is not None else None
        if current in bodies and not (current.visitor and not main.visitor):
            return  # the main track stays main while it is on the body, unless it is a visitor's and another is there
        inc.main = main.track_id
        if main.detector.recent_z < main.detector.up_level:
            inc.x, inc.y, inc.z = main.detector.where
        self._follow(inc)

    def _follow(self, inc: Incident) -> None:
        """The incident's alarm says where the body is and which tracks carried it."""
        a = self.alarms.get(inc.alarm) if inc.alarm else None
        if a is not None:
            a.x, a.y, a.z = inc.x, inc.y, inc.z
            a.track_id = inc.main if inc.main is not None else a.track_id
            a.track_ids = list(inc.track_ids)

    def _open_fall(self, room: str, t: float, inc: Incident, started: float, reason: str) -> AlarmChange:
        a = self._new("fall", room, t, "suspected", started, reason, track_id=inc.main if inc.main is not None else inc.track_ids[-1],
                      x=inc.x, y=inc.y, z=inc.z, track_ids=list(inc.track_ids))
        inc.alarm = a.alarm_id
        return a.snapshot(t)

    def _end(self, rs: RoomState, inc: Incident, t: float, why: str) -> list[AlarmChange]:
        """The incident is over (the person got up, left, or was never there): close its alarm."""
        if inc in rs.incidents:
            rs.incidents.remove(inc)
        for o in rs.watches.values():
            if o.incident is inc:
                o.incident, o.role = None, None
        a = self.alarms.get(inc.alarm) if inc.alarm else None
        if a is None:
            return []
        return [self._close(a.alarm_id, t, "cancelled" if a.state == "suspected" else "resolved", why)]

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
            elif (zone := rs.zones.risky_zone(zid)) is not None and zone.contains(x, y):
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
        where = ("since the system started (someone still since before then is not seen)" if self.unseen_since_start
                 else f"(last in {room})")
        a = self._new("inactivity", room, t, "confirmed", seen, f"nobody seen for {rule.hours:g} daytime hours {where}")
        self.inactivity_alarm = a.alarm_id
        return [a.snapshot(t)]

    def _cameras(self, t: float) -> list[AlarmChange]:
        after = self.site.rules.camera_offline.after_s
        out: list[AlarmChange] = []
        for (room, camera), cw in self.cameras.items():
            if cw.alarm or cw.handled:
                continue
            heard = cw.last_report if cw.last_report is not None else self.cameras_expected_since
            if heard is not None and self.deaf_until is not None:
                heard = max(heard, self.deaf_until)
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
                self.last_seen, self.unseen_since_start = None, False  # armed again when somebody is seen
        elif a.kind == "camera_offline":
            cw = self.cameras.get((a.room, a.camera))
            if cw is not None:
                cw.alarm, cw.handled = None, handled
        else:
            for inc in self.rooms[a.room].incidents:
                if inc.alarm == alarm_id:
                    inc.alarm, inc.handled = None, handled
            for w in self.rooms[a.room].watches.values():
                for zid, aid in list(w.zone_alarm.items()):
                    if aid == alarm_id:
                        del w.zone_alarm[zid]
                        w.zone_out_since.pop(zid, None)
                        if handled:
                            w.zone_handled.add(zid)
        return change
