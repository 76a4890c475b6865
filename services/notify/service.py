"""The notify shell: bus, outbox, sender threads, clock and the REST endpoints around the core.

Threads:
- the bus dispatcher hands each AlarmEvent to the core and writes what it returns to the
  outbox (one SQLite transaction: the rows and the core's case state) before anything is sent;
- ``escalate`` ticks the core at each step deadline (a restart resumes where it was: the cases
  come back from the outbox and a step that timed out while the process was down moves on);
- ``sender-N`` threads claim due rows and make one attempt each: sent, retried with
  exponential backoff (Retry-After honoured), or failed for good (the core escalates past).
- ``watch-alarm`` follows the alarm service's Zenoh liveliness token: gone for longer than
  ``reliability.watching.alarm_gone_s`` (or no router at all), nobody watches any room, and
  notify itself raises a ``not_watching`` case (resolved when the alarm service is back).

Faults (docs/RELIABILITY.md): when the outbox cannot write (disk full), notifications are sent
anyway from memory (send first), the fault is loud (log, ``/readyz`` 503, ``/status``), and
they are written to the outbox once it writes again.  One alarm that cannot be handled (a bug,
a strange event) is logged and never holds back another alarm's notifications.
HTTP: ``/twilio/*`` (signed by Twilio), ``/maps/*`` (token-signed links), ``/livez`` and
``/readyz`` are public; everything else needs the bearer token unless asked from this machine.
"""
from __future__ import annotations

import dataclasses
import hashlib
import hmac
import ipaddress
import json
import logging
import sqlite3
import threading
import time
import urllib.request
from collections import Counter
from pathlib import Path
from typing import Any, Callable, Iterable

from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from services.common import keys
from services.common.clock import SteadyClock
from services.common.config.site import BusConfig, Site
from services.common.schema import AlarmEvent
from services.common.secrets import SecretError, describe, secret
from services.common.service import Service, fail_start

from . import api
from .channels import AlarmApi, Console, Result, Twilio, Webhook
from .escalation import ALARM_API, CLOSING, Case, Escalator, Notification
from .outbox import IN_DOUBT, Outbox, OutboxError, Row
from .texts import Texts
from .trust import alarm_state, confirms

log = logging.getLogger(__name__)
logging.getLogger("twilio.http_client").setLevel(logging.WARNING)  # it logs every request's headers at INFO
CASE_MEMORY_S = 7 * 24 * 3600.0  # cases this recent come back after a restart (late events stay ignored)


def alarm_api_url(site: Site) -> str:
    if site.notify.alarm_api_url:
        return site.notify.alarm_api_url
    ep = site.services.alarm
    host = "127.0.0.1" if ep.host in ("0.0.0.0", "::", "") else ep.host
    return f"http://{host}:{ep.port}"


PUBLIC_PATHS = ("/livez", "/readyz", "/twilio/status", "/twilio/gather")
ALARM_GONE_PREFIX = "not-watching-alarm-service-"


def loopback(scope: dict) -> bool:
    client = scope.get("client")
    try:
        return client is not None and ipaddress.ip_address(client[0]).is_loopback
    except ValueError:
        return False


UNREACHED = ("failed", "undelivered", "busy", "no-answer", "canceled")  # the provider's delivery states that reached nobody


def reached(row: Row, dry_run: bool) -> bool:
    """Whether an outbox row reached its contact as far as notify knows: sent, and no status callback
    saying it was not delivered or answered; or only logged in a dry run the site asked for (``dry_run``:
    not one for want of Twilio credentials, where nobody hears of anything)."""
    return (row.state == "dry-run" and dry_run) or (row.state == "sent" and (row.delivery or "") not in UNREACHED)


class NotifyService(Service):
    name = "notify"
    tokens = ("api_token",)
    untold_check_s = 30.0  # how often notify asks the alarm service about the alarms it reached nobody of

    def __init__(self, site: Site, host: str | None = None, port: int | None = None, data_dir: str | Path | None = None,
                 bus_cfg: BusConfig | None = None, clock: Callable[[], float] | None = None):
        # everything metric_families reads exists before the base class registers the collector
        self.cfg = site.notify
        # escalation steps and retries wait on a clock that never steps (an NTP step back held them for as long)
        self.clock = clock = clock or SteadyClock()
        self.texts = Texts(self.cfg.languages, site.timezone)
        places = {r.id: (frozenset(z.id for z in r.zones), frozenset(c.id for c in r.cameras)) for r in site.rooms}
        self.core = Escalator(site.contacts, site.escalation, self.texts, {r.id: r.name or r.id for r in site.rooms}, self.cfg.resident,
                              places)
        self._closing: dict[str, tuple[AlarmEvent, float, float]] = {}  # alarm id -> (closing event, first seen, next check)
        self.closing_refused: Counter = Counter()  # why closing events from the bus were not believed
        try:
            self.outbox = Outbox(Path(data_dir or site.storage.data_dir) / "outbox.db")
        except OutboxError as exc:
            raise fail_start(str(exc)) from None
        self.outbox_error: str | None = None
        self.outbox_failures = 0
        self._held: list[Notification] = []  # queued while the outbox could not write (sent from memory)
        self._held_cases: dict[str, Any] = {}
        self._memory: list[tuple[float, int, Notification]] = []  # (due, attempts, note) to send from memory
        self._memory_sent: dict[tuple, Result] = {}  # key -> result of a note sent from memory, recorded later
        self._in_flight: set[tuple] = set()  # keys being sent from memory right now
        self.alarm_alive: dict[str, bool] = {}
        self.alarm_gone_since: float | None = clock()
        self._gone_case = next((c.alarm_id for c in self.core.open_cases() if c.alarm_id.startswith(ALARM_GONE_PREFIX)), None)
        try:
            self.auth_token = secret("twilio_auth_token")
            self.twilio = Twilio(self.cfg, secret("twilio_account_sid"), self.auth_token, self.texts, clock)
            self.channels = {"webhook": Webhook(secret("webhook_secret"), self.cfg.request_timeout_s, clock), "console": Console(),
                             ALARM_API: AlarmApi(alarm_api_url(site), secret("api_token"), self.cfg.request_timeout_s, clock)}
        except SecretError as exc:
            raise fail_start(str(exc)) from None
        self.counters: Counter = Counter()  # (channel, outcome) -> count
        self._lock = threading.RLock()  # the core and the order of outbox writes
        self._work = threading.Condition()
        self._generation = 0
        self._recovered = threading.Event()
        self._workers: list[threading.Thread] = []
        self.core.load(self.outbox.cases(since=clock() - CASE_MEMORY_S), now=clock())
        try:
            self.outbox.due_by(clock())  # a retry due after now by a clock that was ahead: due now
        except OutboxError as exc:  # its senders report the outbox failing as they write
            log.error("notify: %s", exc)
        ep = site.services.notify
        self.caught_up = 0
        self.catch_up_error: str | None = None
        self._caught: set[str] = set()  # confirmed alarms the catch-up handed over (the alarm service still lists them)
        super().__init__(site, "main", host or ep.host, port or ep.port, bus_cfg)

    # ---------------------------------------------------------------- hooks
    def on_bus_open(self) -> None:
        self.bus.subscribe(keys.all_alarms(self.site.site), self._on_event, AlarmEvent)
        try:
            self.bus.follow_alive(self.site.site, "alarm", self.alarm_alive)
        except Exception as exc:  # noqa: BLE001 - without it, the watch counts the alarm service as gone: loud, not silent
            log.error("notify: no liveliness subscription (%s); the alarm service will count as gone", exc)

    def start_workers(self) -> None:
        sender_stall = 2 * self.cfg.request_timeout_s + 10.0  # one attempt may wait for Twilio that long
        self._workers = [self.spawn(self._recover, "recover"), self.spawn(self._escalate, "escalate", heartbeat=True),
                         self.spawn(self._catch_up, "catch-up"), self.spawn(self._watch_alarm, "watch-alarm", heartbeat=True),
                         self.spawn(self._check_closing, "check-closing", heartbeat=True, stall_s=2 * self.cfg.request_timeout_s + 10.0)]
        self._workers += [self.spawn(self._sender, f"sender-{i}", heartbeat=True, stall_s=sender_stall) for i in range(self.cfg.senders)]

    def stop_workers(self) -> None:
        self._signal()
        deadline = time.monotonic() + 3.0
        for t in self._workers:
            t.join(max(0.0, deadline - time.monotonic()))
        if not any(t.alive for t in self._workers):
            self.outbox.close()

    def readiness(self) -> list[str]:
        if self.outbox_error:
            return [f"outbox: cannot write {self.outbox.path} ({self.outbox_error}); {len(self._held)} notification(s) "
                    "sent from memory, not yet recorded"]
        return self.site.untold() + [why for _, why in self._untold()]

    def _untold(self) -> list[tuple[Case | None, str]]:
        """A confirmed alarm of an escalating kind that nobody was reached of, a contact's time to answer
        (``step_timeout_s``) after it was confirmed or once its escalation is exhausted: every SMS and call
        failed (a released sender number, revoked credentials, every number refused, Twilio unreachable).
        Each with why (the case None: the outbox cannot be read)."""
        now = self.clock()
        with self._lock:
            cases = [c for c in self.core.open_cases() if c.mode == "escalate" and c.state == "confirmed"
                     and (c.exhausted or now - c.confirmed_at >= self.site.escalation.step_timeout_s)]
        out: list[tuple[Case | None, str]] = []
        for c in cases:
            try:
                rows = [r for r in self.outbox.rows(c.alarm_id) if r.purpose == "alarm"]
            except (sqlite3.Error, OutboxError) as exc:
                out.append((None, f"outbox: cannot be read ({exc})"))
                break
            if not any(reached(r, self.cfg.dry_run) for r in rows):
                errors = {r.error for r in rows if r.error}
                if any(r.state == "dry-run" for r in rows):
                    errors.add(self.twilio.dry_run_reason() or "dry-run")
                out.append((c, f"nobody was reached of alarm {c.alarm_id} ({c.kind}, room {c.room}): "
                               f"{len(rows)} notification(s), none delivered" + (f" ({'; '.join(sorted(errors))[:200]})" if errors else "")))
        return out

    def _recheck_untold(self, base: str, token: str | None, now: float) -> None:
        """Ask the alarm service about each alarm nobody was reached of: one acknowledged or closed meanwhile
        (by the dashboard, or while notify was down, its event never heard) is closed here too, or notify
        would stay not ready for an alarm that is over."""
        for case, _ in self._untold():
            if case is None:
                continue
            self.beat()
            state, _error = alarm_state(base, case.alarm_id, token, self.cfg.request_timeout_s)
            if state in CLOSING:
                log.info("notify: alarm %s is %s at the alarm service (its event was not heard here)", case.alarm_id, state)
                self._apply(AlarmEvent(alarm_id=case.alarm_id, room=case.room, kind=case.kind, state=state,
                                       src="alarm/main (checked)"), now)

    def protected(self, scope: dict) -> bool:
        path = scope.get("path", "")
        return not (path in PUBLIC_PATHS or path.startswith("/maps/") or loopback(scope))

    def readyz_details(self) -> dict[str, Any]:
        reason = self.twilio.dry_run_reason()
        return {"dry_run": bool(reason), "notes": [reason] if reason else []}

    def details(self) -> dict[str, Any]:
        with self._lock:
            open_cases = [{"alarm_id": c.alarm_id, "room": c.room, "kind": c.kind, "state": c.state, "step": c.step,
                           "exhausted": c.exhausted, "notified": list(c.notified)} for c in self.core.open_cases()]
        return {"notify": {
            "dry_run": self.twilio.dry_run_reason() or False,
            "secrets": {n: describe(n) for n in ("twilio_account_sid", "twilio_auth_token", "webhook_secret", "api_token")},
            "outbox": self.outbox.counts(), "open_alarms": open_cases,
            "attempts": {f"{ch}/{outcome}": n for (ch, outcome), n in sorted(self.counters.items())},
            "catch_up": {"alarms": self.caught_up, "error": self.catch_up_error},
            "outbox_fault": {"error": self.outbox_error, "failures": self.outbox_failures, "held": len(self._held)},
            "alarm_service": {"alive": sorted(i for i, up in self.alarm_alive.items() if up),
                              "gone_for_s": None if self.alarm_gone_since is None else round(self.clock() - self.alarm_gone_since, 1)},
            "broken_alarms": dict(self.core.broken),
            "closing_events": {"checking": sorted(self._closing), "not_believed": dict(self.closing_refused)},
        }}

    def metric_families(self) -> Iterable:
        c = CounterMetricFamily("eldercare_notify_attempts", "Send attempts by channel and outcome", labels=["channel", "outcome"])
        for (ch, outcome), n in sorted(self.counters.items()):
            c.add_metric([ch, outcome], n)
        yield c
        g = GaugeMetricFamily("eldercare_notify_outbox_rows", "Outbox rows by state", labels=["state"])
        for state, n in sorted(self.outbox.counts().items()):
            g.add_metric([state], n)
        yield g
        g = GaugeMetricFamily("eldercare_notify_open_alarms", "Alarms notify is escalating or has open")
        g.add_metric([], len(self.core.open_cases()))
        yield g

    def add_routes(self, app) -> None:
        api.add_routes(app, self)

    # ------------------------------------------------------------ the core
    def _commit(self, notes: list[Notification], now: float) -> None:
        """Write the core's output and state (caller holds the lock); wake the senders."""
        cases = self.core.take_dirty()
        if self._held:
            self._write_held(now)
        if self._held:
            self._hold(notes, cases, now, self.outbox_error or "outbox failing")
            return
        try:
            new = self.outbox.record(notes, cases, now)
            for case in cases:
                if case.state in CLOSING:
                    n = self.outbox.cancel_pending(case.alarm_id, ("alarm", "technical"), now)
                    if n:
                        log.info("alarm %s is %s: %d pending notification(s) cancelled", case.alarm_id, case.state, n)
        except OutboxError as exc:
            self._hold(notes, cases, now, str(exc))
            return
        for n in notes:
            log.info("queued %s/%s: %s by %s (%s)", n.alarm_id, n.step, n.contact, n.channel, n.purpose)
        if new:
            self._signal()

    # ------------------------------------------------------ outbox faults
    def _outbox_failed(self, error: str) -> None:
        self.outbox_failures += 1
        if self.outbox_error is None:
            log.error("OUTBOX FAILING: %s; notifications are sent from memory and recorded when it writes again", error)
        self.outbox_error = error

    def _hold(self, notes: list[Notification], cases, now: float, error: str) -> None:
        """Send first: the outbox cannot take these, so they go out from memory now."""
        self._outbox_failed(error)
        self._held.extend(notes)
        for c in cases:
            self._held_cases[c.alarm_id] = c
        for n in notes:
            log.warning("not recorded (outbox failing), sending from memory: %s/%s to %s by %s", n.alarm_id, n.step, n.contact, n.channel)
            self._memory.append((now, 0, n))
        if notes:
            self._signal()

    def _write_held(self, now: float) -> None:
        """The outbox writes again: record what was held; what already went out is marked sent.
        (Not while one is being sent from memory: its outcome is not known yet.)"""
        if self._in_flight:
            return
        notes, cases = list(self._held), list(self._held_cases.values())
        try:
            self.outbox.record(notes, cases, now)
            for n in notes:
                result = self._memory_sent.get(n.key)
                row = self.outbox.find(n.key)
                if row is not None and result is not None and result.outcome in ("sent", "dry-run"):
                    self.outbox.mark_sent(row.id, now, result.provider_id, result.outcome, result.delivery)
        except OutboxError as exc:
            self._outbox_failed(str(exc))
            return
        written = {n.key for n in notes}
        self._memory = [m for m in self._memory if m[2].key not in written]  # the outbox's senders take over
        self._held, self._held_cases = [], {}
        for k in written:
            self._memory_sent.pop(k, None)
        log.warning("outbox writes again: %d notification(s) sent or queued from memory are recorded", len(notes))
        self.outbox_error = None
        self._signal()

    def _send_from_memory(self) -> bool:
        """One due notification of the memory queue (outbox failing); True when there was one."""
        now = self.clock()
        with self._lock:
            due = [m for m in self._memory if m[0] <= now]
            if not due:
                return False
            item = min(due, key=lambda m: m[0])
            self._memory.remove(item)
            _, attempts, n = item
            case = self.core.cases.get(n.alarm_id)
            if n.purpose in ("alarm", "technical") and case is not None and case.state in CLOSING:
                return True  # the alarm ended before this went out
            self._in_flight.add(n.key)
        row = Row(0, n.alarm_id, n.step, n.contact, n.channel, n.purpose, n.language, n.text, dict(n.data), "sending",
                  attempts + 1, now, now, now, None, None, None, None, None)
        contact = self.core.by_id.get(n.contact)
        if contact is None:
            with self._lock:
                self._in_flight.discard(n.key)
            return True
        try:
            result = self._attempt(row, contact)
        except Exception as exc:  # noqa: BLE001
            result = Result("retry", error=f"internal error: {type(exc).__name__}")
        self.counters[(n.channel, result.outcome)] += 1
        with self._lock:
            self._in_flight.discard(n.key)
            if result.outcome == "retry" and row.attempts < self.cfg.max_attempts:
                delay = min(self.cfg.retry_max_s, self.cfg.retry_initial_s * 2 ** (row.attempts - 1))
                self._memory.append((now + delay, row.attempts, n))
            else:
                self._memory_sent[n.key] = result
        log.warning("sent from memory (outbox failing): %s/%s to %s by %s: %s", n.alarm_id, n.step, n.contact, n.channel, result.outcome)
        return True

    def _on_event(self, key: str, ev: AlarmEvent) -> None:
        if ev.state == "suspected":
            log.info("alarm %s (%s in %s) is suspected; notify waits for it to be confirmed", ev.alarm_id, ev.kind, ev.room)
            return
        if key != "catch-up" and (key != self._key_of(ev) or ev.alarm_id.startswith(ALARM_GONE_PREFIX)):
            self.closing_refused["key differs from the event"] += 1
            log.warning("notify: an alarm event on %s says it is alarm %s of room %r: not believed", key, ev.alarm_id, ev.room)
            return
        now = self.clock()
        if ev.state in CLOSING:
            case = self.core.cases.get(ev.alarm_id)
            if case is None or case.state not in ("confirmed", "acknowledged"):
                return  # nothing of ours to stop
            with self._lock:  # believed once the alarm service confirms it (services/notify/trust.py)
                if ev.alarm_id not in self._closing:
                    self._closing[ev.alarm_id] = (ev, now, now)
            self._signal()
            return
        self._apply(ev, now)

    def _key_of(self, ev: AlarmEvent) -> str | None:
        """The key the alarm service puts this event on; None when its room or id could be on no key."""
        try:
            return keys.alarm(self.site.site, ev.room, ev.alarm_id)
        except ValueError:
            return None

    def _check_closing(self) -> None:
        """Ask the alarm service about each closing event from the bus; apply the ones it bears out; and
        every ``untold_check_s`` about the alarms nobody was reached of (``_recheck_untold``)."""
        base, token = alarm_api_url(self.site), secret("api_token")
        untold_at = self.clock()
        while not self.stopping.is_set():
            self.beat()
            now = self.clock()
            if now >= untold_at:
                untold_at = now + self.untold_check_s
                self._recheck_untold(base, token, now)
            with self._lock:
                due = [(aid, v) for aid, v in self._closing.items() if v[2] <= now]
            for aid, (ev, first, _) in due:
                state, error = alarm_state(base, aid, token, self.cfg.request_timeout_s)
                with self._lock:
                    if state is not None and confirms(ev.state, state):
                        del self._closing[aid]
                        self._apply(dataclasses.replace(ev, state=state), now)  # the state the alarm service has
                        continue
                    if state is not None or error == "unknown alarm" or now - first > self.cfg.closing_check_s:
                        del self._closing[aid]
                        why = f"the alarm service says {state}" if state else error
                        self.closing_refused[why if state is None else "the alarm service says otherwise"] += 1
                        log.warning("notify: a %s event for alarm %s was not believed (%s); its escalation goes on", ev.state, aid, why)
                        continue
                    self._closing[aid] = (ev, first, now + 2.0)  # the alarm service cannot say now: ask again, go on escalating
                    log.warning("notify: cannot check the %s event for alarm %s with the alarm service (%s); asking again", ev.state, aid, error)
            with self._work:
                self._work.wait(0.5)

    def _apply(self, ev: AlarmEvent, now: float) -> None:
        with self._lock:
            try:
                notes = self.core.on_event(ev, now)
            except Exception:  # noqa: BLE001 - one alarm that cannot be handled never blocks another
                self.core.broken[ev.alarm_id] = self.core.broken.get(ev.alarm_id, 0) + 1
                log.exception("alarm %s: notify cannot handle its %s event; the other alarms go on", ev.alarm_id, ev.state)
                return
            self._commit(notes, now)

    def _watch_alarm(self) -> None:
        """The alarm service gone from liveliness (or no router) too long: nobody watches any room."""
        gone_s = self.site.reliability.watching.alarm_gone_s
        while not self.stopping.wait(1.0):
            self.beat()
            now = self.clock()
            alive = any(self.alarm_alive.values()) and self.bus.connected()
            if alive:
                self.alarm_gone_since = None
            elif self.alarm_gone_since is None:
                self.alarm_gone_since = now
            case = self.core.cases.get(self._gone_case) if self._gone_case else None
            is_open = case is not None and case.state in ("confirmed", "acknowledged")
            if not alive and not is_open and now - self.alarm_gone_since >= gone_s:
                why = "the alarm service is not running" if self.bus.connected() else "notify cannot reach the Zenoh router"
                self._local_case("confirmed", f"{why} (gone for {now - self.alarm_gone_since:.0f} s)", self.alarm_gone_since, now)
            elif alive and is_open:
                self._local_case("resolved", "the alarm service is back", case.event.get("started_ns", 0) / 1e9, now)

    def _local_case(self, state: str, reason: str, started: float, now: float) -> None:
        with self._lock:
            if state == "confirmed":  # each outage is a case of its own
                self._gone_case = ALARM_GONE_PREFIX + time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(started))
            ev = AlarmEvent(alarm_id=self._gone_case, room="", kind="not_watching", state=state, reason=reason,
                            started_ns=int(started * 1e9), t_ns=int(now * 1e9), src="notify/main")
            log.error("NOT WATCHING: %s", reason) if state == "confirmed" else log.warning("watching again: %s", reason)
            self._commit(self.core.on_event(ev, now), now)

    def _catch_up(self) -> None:
        """The bus keeps no history: an alarm confirmed while notify was down (or not yet started,
        or before its subscription reached the router after a restart of either: the alarm service
        then publishes to no one) would never be notified.  So at start and every ``catch_up_s``
        ask the alarm service for its confirmed alarms and treat each one notify has no case of as
        a live event; retried with backoff while the alarm service does not answer."""
        base = alarm_api_url(self.site)
        url = f"{base.rstrip('/')}/alarms?state=confirmed&limit=200"
        delay = 1.0
        while not self.stopping.is_set():
            try:
                with urllib.request.urlopen(url, timeout=self.cfg.request_timeout_s) as resp:
                    rows = json.loads(resp.read())
                if not isinstance(rows, list):
                    raise ValueError(f"a list of alarms expected, got {type(rows).__name__}")
            except (OSError, ValueError) as exc:
                self.catch_up_error = f"{url}: {exc}"
                self.stopping.wait(delay)
                delay = min(delay * 2, self.cfg.catch_up_s)
                continue
            self.catch_up_error, delay = None, 1.0
            listed = {row.get("alarm_id") for row in rows if isinstance(row, dict) and isinstance(row.get("alarm_id"), str)}
            self._caught &= listed  # forgotten once the alarm service no longer lists it as confirmed
            for row in rows:
                aid = row.get("alarm_id") if isinstance(row, dict) else None
                if not isinstance(aid, str):
                    log.warning("notify: catch-up: a row without an alarm id from %s: %.200r", url, row)
                    continue
                with self._lock:
                    known = aid in self.core.cases or aid in self._caught  # handled, or handed over already (an ignored kind opens no case)
                if known:
                    continue
                try:
                    ev = AlarmEvent(alarm_id=row["alarm_id"], room=row["room"], kind=row["kind"], state=row["state"],
                                    reason=row.get("reason", ""), track_id=row.get("track_id"), x=row.get("x"), y=row.get("y"),
                                    z=row.get("z"), started_ns=int(float(row.get("started", 0)) * 1e9), zone=row.get("zone"),
                                    camera=row.get("camera"), t_ns=int(float(row["t"]) * 1e9), src="alarm/main (catch-up)")
                    ev.check_fields()
                    ev.validate()
                except (KeyError, TypeError, ValueError, OverflowError, AttributeError) as exc:  # DecodeError is a ValueError
                    log.warning("notify: catch-up: cannot use alarm %r from %s: %s", aid, url, exc)
                    continue
                # resolved or cancelled since the list was made (its closing event, with no case yet, was nothing to stop):
                # not opened; an alarm service that cannot say now is believed as it listed it (better twice than never)
                state, _ = alarm_state(base, aid, secret("api_token"), self.cfg.request_timeout_s)
                self._caught.add(aid)
                if state is not None and state != "confirmed":
                    continue
                self.caught_up += 1
                log.warning("notify: catch-up: alarm %s is confirmed and notify had not heard of it", ev.alarm_id)
                self._on_event("catch-up", ev)
            self.stopping.wait(self.cfg.catch_up_s)

    def acknowledge(self, alarm_id: str, contact: str) -> bool:
        """A keypad acknowledgement; False when the alarm was not waiting for one."""
        now = self.clock()
        with self._lock:
            notes = self.core.acknowledge(alarm_id, contact, now)
            self._commit(notes, now)
        if notes:
            log.info("alarm %s acknowledged by %s (keypad)", alarm_id, contact)
        return bool(notes)

    def delivery_failed(self, row: Row) -> None:
        now = self.clock()
        with self._lock:
            self._commit(self.core.channel_failed(row.alarm_id, row.contact, row.channel, now), now)

    def _escalate(self) -> None:
        while not self.stopping.is_set():
            self.beat()
            now = self.clock()
            with self._lock:
                if self._held:
                    self._write_held(now)
                self._commit(self.core.tick(now), now)
                deadline = self.core.next_deadline()
            self.stopping.wait(min(1.0, max(0.02, deadline - now)) if deadline is not None else 0.5)

    # ------------------------------------------------------------- sending
    def _signal(self) -> None:
        with self._work:
            self._generation += 1
            self._work.notify_all()

    def _already_sent(self, row: Row, contact) -> bool:
        """For a row whose last attempt may have reached Twilio: ask Twilio (until it answers);
        if it has the message or call, record it as sent and do not send it again."""
        if row.channel not in ("sms", "call") or self.twilio.dry_run:
            return False
        found = self.twilio.find_sent(row, contact, row.created)
        while found is False and not self.stopping.wait(self.cfg.retry_initial_s):
            self.beat()
            found = self.twilio.find_sent(row, contact, row.created)
        if found:
            log.warning("row %d (%s to %s) had reached Twilio as %s: not sent again", row.id, row.channel, row.contact, found)
            self.outbox.mark_sent(row.id, self.clock(), found)
        return bool(found)

    def _recover(self) -> None:
        """Rows in flight when the process died: ask Twilio whether they went out, then start sending."""
        for row in self.outbox.in_flight():
            contact = self.core.by_id.get(row.contact)
            if contact is not None and self._already_sent(row, contact):
                continue
            log.warning("row %d (%s to %s) was in flight at the crash; sending it again", row.id, row.channel, row.contact)
            self.outbox.release(row.id, self.clock())
        self._recovered.set()
        self._signal()

    def _sender(self) -> None:
        while not self._recovered.wait(1.0):
            self.beat()
        while not self.stopping.is_set():
            self.beat()
            with self._work:
                generation = self._generation
            if self._send_from_memory():
                continue
            try:
                rows = self.outbox.claim_due(self.clock())
                if rows:
                    self._deliver(rows[0])
                    continue
                due = self.outbox.next_due()
            except OutboxError as exc:
                self._outbox_failed(str(exc))
                due = self.clock() + 1.0
            timeout = 1.0 if due is None else min(1.0, max(0.01, due - self.clock()))
            with self._work:
                self._work.wait_for(lambda: self._generation != generation or self.stopping.is_set(), timeout)

    def _deliver(self, row: Row) -> None:
        contact = self.core.by_id.get(row.contact)
        now = self.clock()
        with self._lock:
            case = self.core.cases.get(row.alarm_id)
            stale = row.purpose in ("alarm", "technical") and case is not None and case.state in CLOSING
        if contact is None:
            self.outbox.mark_failed(row.id, now, f"contact {row.contact!r} is not in the site configuration any more")
            return
        if stale:
            self.outbox.mark_cancelled(row.id, now)
            return
        if (row.error or "").startswith(IN_DOUBT) and self._already_sent(row, contact):
            return
        try:
            result = self._attempt(row, contact)
        except Exception as exc:  # a bug in a channel must not lose the row
            log.exception("sending row %d failed unexpectedly", row.id)
            result = Result("retry", error=f"internal error: {type(exc).__name__}")
        try:
            self._record(row, result)
        except OutboxError as exc:  # sent, but not recorded: loud; the row stays 'sending' and is checked at the next start
            self._outbox_failed(str(exc))
            log.error("row %d (%s to %s) went out as %s but the outbox cannot record it: %s", row.id, row.channel, row.contact,
                      result.outcome, exc)

    def _attempt(self, row: Row, contact) -> Result:
        if row.channel == "sms":
            return self.twilio.sms(row, contact, self.map_url(row))
        if row.channel == "call":
            return self.twilio.call(row, contact)
        return self.channels[row.channel].send(row, contact)

    def _record(self, row: Row, result: Result) -> None:
        now = self.clock()
        outcome = result.outcome
        if outcome == "retry" and row.attempts >= self.cfg.max_attempts:
            outcome, result.error = "failed", f"{result.error} (gave up after {row.attempts} attempts)"
        self.counters[(row.channel, outcome)] += 1
        if outcome in ("sent", "dry-run"):
            self.outbox.mark_sent(row.id, now, result.provider_id, outcome, result.delivery)
        elif outcome == "retry":
            delay = min(self.cfg.retry_max_s, self.cfg.retry_initial_s * 2 ** (row.attempts - 1))
            delay = max(delay, min(result.retry_after or 0.0, self.cfg.retry_max_s))
            log.warning("%s to %s for %s failed (%s); retry %d in %.1f s", row.channel, row.contact, row.alarm_id, result.error, row.attempts, delay)
            self.outbox.mark_retry(row.id, now + delay, now, result.error or "", result.code, result.in_doubt)
        else:
            log.error("%s to %s for %s failed for good: %s", row.channel, row.contact, row.alarm_id, result.error)
            self.outbox.mark_failed(row.id, now, result.error or "", result.code)
            self.delivery_failed(row)

    # ---------------------------------------------------------------- maps
    def map_token(self, alarm_id: str) -> str:
        return hmac.new((self.auth_token or "").encode(), alarm_id.encode(), hashlib.sha256).hexdigest()[:24]

    def map_url(self, row: Row) -> str | None:
        if not (self.cfg.mms_map and self.cfg.public_base_url and self.auth_token and row.purpose == "alarm"):
            return None
        case = self.core.cases.get(row.alarm_id)
        if case is None or case.event.get("x") is None or case.event.get("y") is None:
            return None
        return f"{self.cfg.public_base_url.rstrip('/')}/maps/{row.alarm_id}.png?token={self.map_token(row.alarm_id)}"
