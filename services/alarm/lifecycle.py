"""The staged life of an alarm and the change records that tell it.

    suspected ──dwell──> confirmed ──ack──> acknowledged ──> resolved
        │ └──────────────ack──────────────────┘    ▲
        └─ up again before the dwell ─> cancelled  └─ person up again, or a carer closed it

Every transition is one :class:`AlarmChange`: the unit that is stored (before anything is
published), published on the bus and written to ``alarms.jsonl`` by ``eldercare replay``.
Zone, inactivity and camera-offline alerts have no suspicion stage: they start ``confirmed``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from services.common import keys
from services.common.schema import ALARM_KINDS, ALARM_STATES, AlarmEvent

from .windows import utc_stamp

OPEN_STATES = ("suspected", "confirmed", "acknowledged")
CLOSED_STATES = ("resolved", "cancelled")
START_STATES = ("suspected", "confirmed")
TRANSITIONS: dict[str, frozenset[str]] = {
    "suspected": frozenset({"confirmed", "acknowledged", "resolved", "cancelled"}),
    "confirmed": frozenset({"acknowledged", "resolved"}),
    "acknowledged": frozenset({"resolved"}),
    "resolved": frozenset(),
    "cancelled": frozenset(),
}
assert set(TRANSITIONS) == set(ALARM_STATES)


class TransitionError(ValueError):
    """A state change that the lifecycle does not allow (e.g. acknowledging a resolved alarm)."""


@dataclass(kw_only=True)
class AlarmFacts:
    """What an alarm is about, as of its latest change."""

    alarm_id: str
    kind: str
    state: str
    room: str
    started: float  # when the situation began (e.g. the person reached the floor)
    reason: str = ""
    track_id: int | None = None  # fall and zone alarms: the track that carries it now
    track_ids: list[int] = dataclasses.field(default_factory=list)  # fall alarms: every track that carried it, in order
    x: float | None = None
    y: float | None = None
    z: float | None = None
    zone: str | None = None
    camera: str | None = None

    def facts(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(AlarmFacts)}
        d["track_ids"] = list(self.track_ids)  # a change keeps the list as it was then
        return d


@dataclass(kw_only=True)
class AlarmChange(AlarmFacts):
    """One state change of one alarm. Times are seconds (epoch in the service, scenario time in replay)."""

    t: float
    by: str | None = None  # who acknowledged or resolved it; None for the rules

    def to_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        for k in ("t", "started"):
            d[k] = round(float(d[k]), 3)
        for k in ("x", "y", "z"):
            d[k] = None if d[k] is None else round(float(d[k]), 3)
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "AlarmChange":
        c = cls(**{f.name: d.get(f.name) for f in dataclasses.fields(cls)})
        c.track_ids = [int(i) for i in (c.track_ids or [])]  # changes stored before the list existed have none
        return c

    def to_event(self, site: str, seq: int = 0, src: str = "alarm/main") -> AlarmEvent:
        return AlarmEvent(alarm_id=self.alarm_id, room=self.room, kind=self.kind, state=self.state, reason=self.reason,
                          track_id=self.track_id, track_ids=list(self.track_ids), x=self.x, y=self.y, z=self.z, started_ns=int(self.started * 1e9),
                          zone=self.zone, camera=self.camera, t_ns=int(self.t * 1e9), seq=seq, src=src)

    def key(self, site: str) -> str:
        return keys.alarm(site, self.room, self.alarm_id)


@dataclass(kw_only=True)
class Alarm(AlarmFacts):
    """An open alarm as the engine holds it: its latest state."""

    @property
    def open(self) -> bool:
        return self.state in OPEN_STATES

    def change(self, t: float, state: str, reason: str, by: str | None = None) -> AlarmChange:
        """Move to ``state`` and return the change (raises TransitionError when not allowed)."""
        if state not in TRANSITIONS[self.state]:
            raise TransitionError(f"alarm {self.alarm_id} is {self.state}; it cannot become {state}")
        self.state, self.reason = state, reason
        return self.snapshot(t, by)

    def snapshot(self, t: float, by: str | None = None) -> AlarmChange:
        return AlarmChange(t=t, by=by, **self.facts())

    @classmethod
    def from_change(cls, c: AlarmChange) -> "Alarm":
        return cls(**c.facts())


def new_alarm_id(kind: str, room: str, t: float, n: int) -> str:
    """Readable, unique and a valid key chunk: ``fall-living-20261213T101502Z-3``."""
    if kind not in ALARM_KINDS:
        raise ValueError(f"alarm kind {kind!r} is not one of {', '.join(ALARM_KINDS)}")
    return keys.chunk(f"{kind.replace('_', '-')}-{room}-{utc_stamp(t)}-{n}", "alarm id")
