"""The pure core of notify: alarm events + clock -> notifications to send.

Synchronous and without I/O: the shell passes the time ``now`` (UTC seconds) in, writes what
comes out to the outbox and feeds delivery results back.

One :class:`Case` per alarm. A confirmed alarm of an escalating kind walks the contact list:
step ``n`` notifies contact ``n % len(contacts)`` on all its usable channels; if nobody
acknowledged within ``step_timeout_s`` the next step starts; after ``max_rounds`` passes over
the list the case is *exhausted* (it stays open, nothing more is sent). A contact whose every
channel failed permanently (an invalid number) is escalated past at once and skipped for the
rest of that alarm. Acknowledged, resolved and cancelled events stop the escalation and tell
every contact already notified, once per state, on their non-call channels.

Every notification carries its unique key ``(alarm_id, step, contact, channel)``; the outbox
refuses a key twice, so re-deriving the same notification (after a restart) sends nothing.
"""
from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

from services.common.config.notify import Contact, Escalation
from services.common.schema import AlarmEvent

from .texts import NAMES, Texts
from .trust import why_text

log = logging.getLogger(__name__)
OPEN = ("confirmed", "acknowledged")
CLOSING = ("acknowledged", "resolved", "cancelled")
ALARM_API = "alarm-api"  # pseudo channel: the keypad acknowledgement sent to the alarm service


@dataclass(frozen=True)
class Notification:
    """One message to one contact on one channel; ``(alarm_id, step, contact, channel)`` is unique."""

    alarm_id: str
    step: str  # "0", "1", … escalation steps; "technical"; a closing state; "ack"
    contact: str
    channel: str  # sms | call | webhook | console | alarm-api
    purpose: str  # alarm | technical | acknowledged | resolved | cancelled | ack
    text: str
    language: str = "en"
    data: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def key(self) -> tuple[str, str, str, str]:
        return (self.alarm_id, self.step, self.contact, self.channel)


@dataclass
class Case:
    """What notify knows of one alarm (persisted by the shell as JSON)."""

    alarm_id: str
    room: str
    kind: str
    state: str  # the alarm's state as notify knows it
    mode: str  # escalate | technical
    event: dict[str, Any]  # the confirmed event's fields, for the texts and the map
    confirmed_at: float
    step: int = -1
    step_started: float = 0.0
    exhausted: bool = False
    notified: list[str] = field(default_factory=list)  # contact ids, in the order first notified
    dead: list[list[str]] = field(default_factory=list)  # [contact, channel] failed permanently
    acked_by: str | None = None
    updated: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Case":
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})

    @property
    def escalating(self) -> bool:
        return self.mode == "escalate" and self.state == "confirmed" and not self.exhausted


class Escalator:
    """Escalation policy of one site. ``cases`` and ``take_dirty`` are what the shell persists."""

    def __init__(self, contacts: list[Contact], escalation: Escalation, texts: Texts,
                 room_names: dict[str, str] | None = None, resident: str | None = None,
                 places: dict[str, tuple[frozenset[str], frozenset[str]]] | None = None):
        """``places``: room id -> (its zone ids, its camera ids) in the site: what a text may name."""
        self.contacts = list(contacts)
        self.by_id = {c.id: c for c in self.contacts}
        self.escalation = escalation
        self.texts = texts
        self.room_names = room_names or {}
        self.resident = resident
        self.places = places
        self.cases: dict[str, Case] = {}
        self._dirty: set[str] = set()
        self.broken: dict[str, int] = {}  # alarm id -> failures of its escalation (logged, isolated)

    # ------------------------------------------------------------ inputs
    def load(self, cases: list[Case], now: float | None = None) -> None:
        """Restore cases persisted before a restart; their times after ``now`` (a clock ahead in the run
        that stored them) taken as ``now``, or the next step would not start for as long."""
        for c in cases:
            if now is not None:
                c.step_started, c.confirmed_at, c.updated = min(c.step_started, now), min(c.confirmed_at, now), min(c.updated, now)
            self.cases[c.alarm_id] = c

    def on_event(self, ev: AlarmEvent, now: float) -> list[Notification]:
        case = self.cases.get(ev.alarm_id)
        if case is None:
            return self._open(ev, now) if ev.state == "confirmed" else []
        if ev.state in CLOSING and case.state in OPEN and not (ev.state == "acknowledged" and case.state == "acknowledged"):
            return self._close(case, ev.state, now)
        return []  # repeated or late events (confirmed twice, suspected after confirmed, …)

    def acknowledge(self, alarm_id: str, contact: str, now: float) -> list[Notification]:
        """A contact acknowledged by keypad: stop, tell the alarm service, tell the others."""
        case = self.cases.get(alarm_id)
        if case is None or case.state != "confirmed":
            return []
        case.acked_by = contact
        ack = Notification(alarm_id, "ack", contact, ALARM_API, "ack", f"acknowledged by {contact} (keypad)")
        return [ack, *self._close(case, "acknowledged", now)]

    def channel_failed(self, alarm_id: str, contact: str, channel: str, now: float) -> list[Notification]:
        """A notification failed permanently: never use that channel again for this alarm;
        if it was the current step's contact and nothing usable is left, escalate past it."""
        case = self.cases.get(alarm_id)
        if case is None or [contact, channel] in case.dead:
            return []
        case.dead.append([contact, channel])
        self._touch(case, now)
        if case.escalating and self._step_contact(case.step).id == contact and not self._channels(case, self.by_id[contact]):
            return self._advance(case, now)
        return []

    def tick(self, now: float) -> list[Notification]:
        """Start the next step of every escalation whose step timed out.  One case that fails
        (a bug, a broken event) is logged and left alone; it never holds back the others."""
        out: list[Notification] = []
        for case in list(self.cases.values()):
            if case.escalating and now >= case.step_started + self.escalation.step_timeout_s:
                try:
                    out += self._advance(case, now)
                except Exception:  # noqa: BLE001 - per-alarm isolation
                    self.broken[case.alarm_id] = self.broken.get(case.alarm_id, 0) + 1
                    case.step_started = now  # tried again at the next step deadline, not in a tight loop
                    log.exception("alarm %s: its escalation step failed; the other alarms go on", case.alarm_id)
        return out

    # ----------------------------------------------------------- queries
    def next_deadline(self) -> float | None:
        times = [c.step_started + self.escalation.step_timeout_s for c in self.cases.values() if c.escalating]
        return min(times) if times else None

    def take_dirty(self) -> list[Case]:
        dirty, self._dirty = self._dirty, set()
        return [self.cases[a] for a in sorted(dirty) if a in self.cases]

    def open_cases(self) -> list[Case]:
        return [c for c in self.cases.values() if c.state in OPEN]

    # ---------------------------------------------------------- internals
    def _touch(self, case: Case, now: float) -> None:
        case.updated = now
        self._dirty.add(case.alarm_id)

    def _open(self, ev: AlarmEvent, now: float) -> list[Notification]:
        policy = self.escalation.policies[ev.kind]
        if policy.mode == "ignore" or not self.contacts:
            return []
        event = {k: v for k, v in dataclasses.asdict(ev).items() if k not in ("seq", "src")}
        case = Case(ev.alarm_id, ev.room, ev.kind, "confirmed", policy.mode, event, now)
        self.cases[case.alarm_id] = case
        self._touch(case, now)
        if policy.mode == "technical":
            techs = [c for c in self.contacts if c.technical] or self.contacts[:1]
            return [n for c in techs for n in self._notify(case, c, "technical", "technical", calls=False)]
        return self._advance(case, now)

    def _steps(self) -> int:
        return len(self.contacts) * self.escalation.max_rounds

    def _step_contact(self, step: int) -> Contact:
        return self.contacts[step % len(self.contacts)]

    def _channels(self, case: Case, contact: Contact, calls: bool | None = None) -> list[str]:
        if calls is None:
            calls = self.escalation.policies[case.kind].calls
        return [ch for ch in contact.channels if [contact.id, ch] not in case.dead and (calls or ch != "call")]

    def _advance(self, case: Case, now: float) -> list[Notification]:
        """Start the next step that has a contact with a usable channel."""
        step = case.step + 1
        while step < self._steps() and not self._channels(case, self._step_contact(step)):
            step += 1
        self._touch(case, now)
        if step >= self._steps():
            case.exhausted = True
            return []
        case.step, case.step_started = step, now
        return self._notify(case, self._step_contact(step), str(step), "alarm")

    def _close(self, case: Case, state: str, now: float) -> list[Notification]:
        case.state = state
        self._touch(case, now)
        out = []
        for cid in case.notified:
            contact = self.by_id.get(cid)
            if contact is None or (state == "acknowledged" and cid == case.acked_by):
                continue
            out += self._notify(case, contact, state, state, calls=False, sms_fallback=True)
        return out

    def _notify(self, case: Case, contact: Contact, step: str, purpose: str, *,
                calls: bool | None = None, sms_fallback: bool = False) -> list[Notification]:
        channels = self._channels(case, contact, calls)
        if not channels and sms_fallback and contact.phone and [contact.id, "sms"] not in case.dead:
            channels = ["sms"]  # a calls-only contact hears that it is over by SMS, not by a call
        template = case.kind if purpose in ("alarm", "technical") else purpose
        if f"{case.kind}_{purpose}" in NAMES:  # e.g. not_watching_resolved: "watching again"
            template = f"{case.kind}_{purpose}"
        try:
            text = self._render(case, contact, template)
        except Exception:  # noqa: BLE001 - a text we cannot render must not stop the notification
            log.exception("alarm %s: cannot render %r; sending a plain text", case.alarm_id, template)
            text = f"eldercare {case.kind.replace('_', ' ')} {purpose} in {case.room or 'every room'}: please check now."
        if channels and contact.id not in case.notified:
            case.notified.append(contact.id)
        return [Notification(case.alarm_id, step, contact.id, ch, purpose, text, contact.language,
                             {"kind": case.kind, "room": case.room}) for ch in channels]

    def _render(self, case: Case, contact: Contact, template: str) -> str:
        """Only the site's names and the alarm's typed fields (services/notify/trust.py): no free text from the bus."""
        ev = case.event
        by = self.by_id[case.acked_by].name if case.acked_by in self.by_id else None
        room = self.room_names.get(case.room) or self.texts.template(contact.language, "every_room")
        zones, cameras = (None, None) if self.places is None else self.places.get(case.room, (frozenset(), frozenset()))
        zone, camera = ev.get("zone"), ev.get("camera")
        if self.places is not None:
            zone = zone if zone in zones else None
            camera = camera if camera in cameras else None
        every_camera = frozenset().union(*(c for _, c in self.places.values())) if self.places else frozenset()
        return self.texts.render(
            contact.language, template, who=self.resident,
            room=room, since=self.texts.since(ev.get("started_ns") or ev.get("t_ns") or 0),
            zone=zone, camera=camera, by=by or self.texts.template(contact.language, "someone"),
            why=why_text(ev.get("reason"), cameras if cameras else every_camera))
