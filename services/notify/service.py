"""The notify shell: bus, outbox, sender threads, clock and the REST endpoints around the core.

Threads:
- the bus dispatcher hands each AlarmEvent to the core and writes what it returns to the
  outbox (one SQLite transaction: the rows and the core's case state) before anything is sent;
- ``escalate`` ticks the core at each step deadline (a restart resumes where it was: the cases
  come back from the outbox and a step that timed out while the process was down moves on);
- ``sender-N`` threads claim due rows and make one attempt each: sent, retried with
  exponential backoff (Retry-After honoured), or failed for good (the core escalates past).
"""
from __future__ import annotations

import hashlib
import hmac
import json
import logging
import threading
import time
import urllib.request
from collections import Counter
from pathlib import Path
from typing import Any, Callable, Iterable

from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily

from services.common import keys
from services.common.config.site import BusConfig, Site
from services.common.schema import AlarmEvent
from services.common.secrets import describe, secret
from services.common.service import Service

from . import api
from .channels import AlarmApi, Console, Result, Twilio, Webhook
from .escalation import ALARM_API, CLOSING, Escalator, Notification
from .outbox import IN_DOUBT, Outbox, Row
from .texts import Texts

log = logging.getLogger(__name__)
logging.getLogger("twilio.http_client").setLevel(logging.WARNING)  # it logs every request's headers at INFO
CASE_MEMORY_S = 7 * 24 * 3600.0  # cases this recent come back after a restart (late events stay ignored)


def alarm_api_url(site: Site) -> str:
    if site.notify.alarm_api_url:
        return site.notify.alarm_api_url
    ep = site.services.alarm
    host = "127.0.0.1" if ep.host in ("0.0.0.0", "::", "") else ep.host
    return f"http://{host}:{ep.port}"


class NotifyService(Service):
    name = "notify"

    def __init__(self, site: Site, host: str | None = None, port: int | None = None, data_dir: str | Path | None = None,
                 bus_cfg: BusConfig | None = None, clock: Callable[[], float] = time.time):
        # everything metric_families reads exists before the base class registers the collector
        self.cfg = site.notify
        self.clock = clock
        self.texts = Texts(self.cfg.languages, site.timezone)
        self.core = Escalator(site.contacts, site.escalation, self.texts, {r.id: r.name or r.id for r in site.rooms}, self.cfg.resident)
        self.outbox = Outbox(Path(data_dir or site.storage.data_dir) / "outbox.db")
        self.auth_token = secret("twilio_auth_token")
        self.twilio = Twilio(self.cfg, secret("twilio_account_sid"), self.auth_token, self.texts, clock)
        self.channels = {"webhook": Webhook(secret("webhook_secret"), self.cfg.request_timeout_s, clock), "console": Console(),
                         ALARM_API: AlarmApi(alarm_api_url(site), secret("api_token"), self.cfg.request_timeout_s, clock)}
        self.counters: Counter = Counter()  # (channel, outcome) -> count
        self._lock = threading.RLock()  # the core and the order of outbox writes
        self._work = threading.Condition()
        self._generation = 0
        self._recovered = threading.Event()
        self._workers: list[threading.Thread] = []
        self.core.load(self.outbox.cases(since=clock() - CASE_MEMORY_S))
        ep = site.services.notify
        self.caught_up = 0
        self.catch_up_error: str | None = None
        super().__init__(site, "main", host or ep.host, port or ep.port, bus_cfg)

    # ---------------------------------------------------------------- hooks
    def on_bus_open(self) -> None:
        self.bus.subscribe(keys.all_alarms(self.site.site), self._on_event, AlarmEvent)

    def start_workers(self) -> None:
        self._workers = [self.spawn(self._recover, "recover"), self.spawn(self._escalate, "escalate"),
                         self.spawn(self._catch_up, "catch-up")]
        self._workers += [self.spawn(self._sender, f"sender-{i}") for i in range(self.cfg.senders)]

    def stop_workers(self) -> None:
        self._signal()
        deadline = time.monotonic() + 3.0
        for t in self._workers:
            t.join(max(0.0, deadline - time.monotonic()))
        if not any(t.is_alive() for t in self._workers):
            self.outbox.close()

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
        new = self.outbox.record(notes, cases, now)
        for n in notes:
            log.info("queued %s/%s: %s by %s (%s)", n.alarm_id, n.step, n.contact, n.channel, n.purpose)
        for case in cases:
            if case.state in CLOSING:
                n = self.outbox.cancel_pending(case.alarm_id, ("alarm", "technical"), now)
                if n:
                    log.info("alarm %s is %s: %d pending notification(s) cancelled", case.alarm_id, case.state, n)
        if new:
            self._signal()

    def _on_event(self, key: str, ev: AlarmEvent) -> None:
        if ev.state == "suspected":
            log.info("alarm %s (%s in %s) is suspected; notify waits for it to be confirmed", ev.alarm_id, ev.kind, ev.room)
            return
        now = self.clock()
        with self._lock:
            self._commit(self.core.on_event(ev, now), now)

    def _catch_up(self) -> None:
        """The bus keeps no history: an alarm confirmed while notify was down (or not yet started)
        would never be notified.  So at start ask the alarm service for the confirmed alarms and
        treat each as a live event (the escalation core ignores alarms it already handles);
        retried until the alarm service answers."""
        url = f"{alarm_api_url(self.site).rstrip('/')}/alarms?state=confirmed&limit=200"
        delay = 1.0
        while not self.stopping.is_set():
            try:
                with urllib.request.urlopen(url, timeout=self.cfg.request_timeout_s) as resp:
                    rows = json.loads(resp.read())
            except (OSError, ValueError) as exc:
                self.catch_up_error = f"{url}: {exc}"
                self.stopping.wait(delay)
                delay = min(delay * 2, 30.0)
                continue
            self.catch_up_error = None
            for row in rows:
                try:
                    ev = AlarmEvent(alarm_id=row["alarm_id"], room=row["room"], kind=row["kind"], state=row["state"],
                                    reason=row.get("reason", ""), track_id=row.get("track_id"), x=row.get("x"), y=row.get("y"),
                                    z=row.get("z"), started_ns=int(float(row.get("started", 0)) * 1e9), zone=row.get("zone"),
                                    camera=row.get("camera"), t_ns=int(float(row["t"]) * 1e9), src="alarm/main (catch-up)")
                    ev.validate()
                except (KeyError, TypeError, ValueError) as exc:
                    log.warning("notify: catch-up: cannot use alarm %r from %s: %s", row.get("alarm_id"), url, exc)
                    continue
                self.caught_up += 1
                log.info("notify: catch-up: alarm %s is confirmed (since before notify started)", ev.alarm_id)
                self._on_event("catch-up", ev)
            return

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
            now = self.clock()
            with self._lock:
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
        self._recovered.wait()
        while not self.stopping.is_set():
            with self._work:
                generation = self._generation
            rows = self.outbox.claim_due(self.clock())
            if rows:
                self._deliver(rows[0])
                continue
            due = self.outbox.next_due()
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
        self._record(row, result)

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
