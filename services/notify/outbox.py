"""The outbox: every notification is written to SQLite (WAL) before it is sent.

A row's key ``(alarm_id, step, contact, channel)`` is UNIQUE, so the same notification is never
queued twice, across restarts too. Row states::

    pending ──claim──> sending ──> sent ──(status callback)──> delivery = delivered / failed …
       ^                  │  └───> failed      (permanent error, or attempts used up)
       └──retry (backoff)─┘
    pending ──> cancelled   (the alarm ended before it went out)
    pending ──> dry-run     (no credentials: logged, not sent)

A row still ``sending`` when the process died may or may not have reached the provider; at
start the shell asks the provider (see ``NotifyService._reconcile``) before it sends it again.
The ``cases`` table holds the escalation core's state per alarm.
"""
from __future__ import annotations

import json
import sqlite3
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from .escalation import Case, Notification


class OutboxError(RuntimeError):
    """The outbox cannot be opened or written (disk full, I/O error); the message names the file."""

SCHEMA = """
CREATE TABLE IF NOT EXISTS notifications (
    id INTEGER PRIMARY KEY,
    alarm_id TEXT NOT NULL, step TEXT NOT NULL, contact TEXT NOT NULL, channel TEXT NOT NULL,
    purpose TEXT NOT NULL, language TEXT NOT NULL, text TEXT NOT NULL, data TEXT NOT NULL,
    state TEXT NOT NULL, attempts INTEGER NOT NULL DEFAULT 0, next_attempt REAL NOT NULL,
    created REAL NOT NULL, updated REAL NOT NULL, sent_at REAL,
    provider_id TEXT, delivery TEXT, error TEXT, error_code INTEGER,
    UNIQUE (alarm_id, step, contact, channel)
);
CREATE INDEX IF NOT EXISTS notifications_due ON notifications (state, next_attempt);
CREATE INDEX IF NOT EXISTS notifications_provider ON notifications (provider_id);
CREATE TABLE IF NOT EXISTS cases (alarm_id TEXT PRIMARY KEY, data TEXT NOT NULL, updated REAL NOT NULL);
"""
COLUMNS = ("id", "alarm_id", "step", "contact", "channel", "purpose", "language", "text", "data", "state", "attempts",
           "next_attempt", "created", "updated", "sent_at", "provider_id", "delivery", "error", "error_code")
FINAL = ("sent", "failed", "cancelled", "dry-run")
IN_DOUBT = "in doubt: "  # error prefix of a row whose last attempt may have reached the provider


@dataclass
class Row:
    id: int
    alarm_id: str
    step: str
    contact: str
    channel: str
    purpose: str
    language: str
    text: str
    data: dict[str, Any]
    state: str
    attempts: int
    next_attempt: float
    created: float
    updated: float
    sent_at: float | None
    provider_id: str | None
    delivery: str | None
    error: str | None
    error_code: int | None

    @classmethod
    def from_db(cls, values: tuple) -> "Row":
        d = dict(zip(COLUMNS, values))
        d["data"] = json.loads(d["data"])
        return cls(**d)

    def public(self) -> dict[str, Any]:
        """The row as ``GET /notifications`` shows it (the text, never credentials)."""
        d = {k: getattr(self, k) for k in COLUMNS if k != "data"}
        d["kind"] = self.data.get("kind")
        return d


class Outbox:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._lock = threading.Lock()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None, timeout=30)
            with self._lock:
                self._db.execute("PRAGMA journal_mode=WAL")
                self._db.execute("PRAGMA synchronous=FULL")  # a row is on disk before the send starts
                self._db.executescript(SCHEMA)
                self._db.execute("PRAGMA quick_check").fetchone()
                self._db.execute("BEGIN IMMEDIATE")  # readable but not writable: refused here, at start
                self._db.execute("ROLLBACK")
        except (sqlite3.Error, OSError) as exc:
            raise OutboxError(f"outbox {self.path}: {exc} (check that it is an eldercare outbox.db on a writable disk)") from None

    def _rollback(self) -> None:
        """Undo an open transaction unless SQLite already did (disk full): the first error is the one that counts."""
        try:
            if self._db.in_transaction:
                self._db.execute("ROLLBACK")
        except sqlite3.Error:
            pass

    def _write(self, fn):
        """Run ``fn`` in one transaction; any SQLite or OS error becomes an OutboxError naming the file."""
        with self._lock:
            try:
                self._db.execute("BEGIN IMMEDIATE")
                out = fn()
                self._db.execute("COMMIT")
                return out
            except BaseException as exc:
                self._rollback()
                if isinstance(exc, (sqlite3.Error, OSError)):
                    raise OutboxError(f"outbox {self.path}: cannot write: {exc}") from exc
                raise

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def _select(self, where: str = "1", args: Iterable[Any] = (), tail: str = "ORDER BY id") -> list[Row]:
        cur = self._db.execute(f"SELECT {', '.join(COLUMNS)} FROM notifications WHERE {where} {tail}", tuple(args))
        return [Row.from_db(r) for r in cur.fetchall()]

    # ----------------------------------------------------------- writing
    def record(self, notifications: list[Notification], cases: list[Case], now: float) -> list[int]:
        """Queue notifications (a key already there is ignored) and store cases, atomically.
        Returns the ids of the rows that are new."""
        def write():
            new = []
            for n in notifications:
                cur = self._db.execute(
                    "INSERT OR IGNORE INTO notifications (alarm_id, step, contact, channel, purpose, language, text, data,"
                    " state, next_attempt, created, updated) VALUES (?, ?, ?, ?, ?, ?, ?, ?, 'pending', ?, ?, ?)",
                    (*n.key, n.purpose, n.language, n.text, json.dumps(n.data), now, now, now))
                if cur.rowcount:
                    new.append(cur.lastrowid)
            for c in cases:
                self._db.execute("INSERT OR REPLACE INTO cases (alarm_id, data, updated) VALUES (?, ?, ?)",
                                 (c.alarm_id, json.dumps(c.to_dict()), now))
            return new
        return self._write(write)

    def claim_due(self, now: float, limit: int = 1) -> list[Row]:
        """Take up to ``limit`` due pending rows and mark them ``sending`` (attempts + 1)."""
        def claim():
            rows = self._select("state = 'pending' AND next_attempt <= ?", (now,), f"ORDER BY next_attempt, id LIMIT {int(limit)}")
            for r in rows:
                r.state, r.attempts = "sending", r.attempts + 1
                self._db.execute("UPDATE notifications SET state = 'sending', attempts = ?, updated = ? WHERE id = ?", (r.attempts, now, r.id))
            return rows
        return self._write(claim)

    def find(self, key: tuple[str, str, str, str]) -> Row | None:
        with self._lock:
            rows = self._select("alarm_id = ? AND step = ? AND contact = ? AND channel = ?", key)
        return rows[0] if rows else None

    def _update(self, row_id: int, now: float, **values: Any) -> None:
        sets = ", ".join(f"{k} = ?" for k in values)
        self._write(lambda: self._db.execute(f"UPDATE notifications SET {sets}, updated = ? WHERE id = ?", (*values.values(), now, row_id)))

    def mark_sent(self, row_id: int, now: float, provider_id: str | None = None, state: str = "sent", delivery: str | None = None) -> None:
        self._update(row_id, now, state=state, provider_id=provider_id, sent_at=now, delivery=delivery, error=None)

    def mark_retry(self, row_id: int, at: float, now: float, error: str, code: int | None = None, in_doubt: bool = False) -> None:
        self._update(row_id, now, state="pending", next_attempt=at, error=(IN_DOUBT if in_doubt else "") + error, error_code=code)

    def mark_failed(self, row_id: int, now: float, error: str, code: int | None = None) -> None:
        self._update(row_id, now, state="failed", error=error, error_code=code)

    def mark_cancelled(self, row_id: int, now: float) -> None:
        self._update(row_id, now, state="cancelled")

    def due_by(self, now: float) -> None:
        """Pending rows due after ``now`` are due at ``now`` (after a restart: see ``Escalator.load``)."""
        self._write(lambda: self._db.execute(
            "UPDATE notifications SET next_attempt = ? WHERE state = 'pending' AND next_attempt > ?", (now, now)))

    def release(self, row_id: int, now: float) -> None:
        """Back to pending, due now (an in-flight row the provider never saw)."""
        self._update(row_id, now, state="pending", next_attempt=now)

    def cancel_pending(self, alarm_id: str, purposes: tuple[str, ...], now: float) -> int:
        marks = ", ".join("?" * len(purposes))
        return self._write(lambda: self._db.execute(
            f"UPDATE notifications SET state = 'cancelled', updated = ? WHERE alarm_id = ? AND state = 'pending' AND purpose IN ({marks})",
            (now, alarm_id, *purposes)).rowcount)

    def set_delivery(self, provider_id: str, status: str, now: float, code: int | None = None) -> Row | None:
        """A provider's status callback; returns the row it belongs to (None: unknown id)."""
        with self._lock:
            rows = self._select("provider_id = ?", (provider_id,))
        if not rows:
            return None
        self._write(lambda: self._db.execute(
            "UPDATE notifications SET delivery = ?, error_code = COALESCE(?, error_code), updated = ? WHERE id = ?",
            (status, code, now, rows[0].id)))
        rows[0].delivery = status
        return rows[0]

    # ----------------------------------------------------------- reading
    def rows(self, alarm_id: str | None = None, limit: int = 1000) -> list[Row]:
        with self._lock:
            if alarm_id is None:
                return self._select("1", (), f"ORDER BY id DESC LIMIT {int(limit)}")[::-1]
            return self._select("alarm_id = ?", (alarm_id,))

    def in_flight(self) -> list[Row]:
        with self._lock:
            return self._select("state = 'sending'")

    def next_due(self) -> float | None:
        with self._lock:
            (t,) = self._db.execute("SELECT MIN(next_attempt) FROM notifications WHERE state = 'pending'").fetchone()
        return t

    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._db.execute("SELECT state, COUNT(*) FROM notifications GROUP BY state").fetchall())

    def cases(self, since: float = 0.0) -> list[Case]:
        with self._lock:
            rows = self._db.execute("SELECT data FROM cases WHERE updated >= ? ORDER BY updated", (since,)).fetchall()
        return [Case.from_dict(json.loads(d)) for (d,) in rows]
