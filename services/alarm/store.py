"""Alarm history in SQLite: every change is committed (WAL, synchronous=FULL) before it is published.

Tables:
- ``changes``: one row per :class:`AlarmChange`, in order, with ``published`` set once the bus
  took it (changes left unpublished by a crash are published again on start);
- ``alarms``: the latest state of each alarm (the queryable history's index).

One connection, guarded by a lock: the service calls it from the bus dispatcher, the tick
thread and the HTTP threads.

Faults: a write that fails (disk full, I/O error, read-only file) raises :class:`StoreError`
naming the file and SQLite's own error; the transaction is rolled back when SQLite has not
already done it itself (a failed ROLLBACK never hides the error that caused it).  Opening a file
that is not a database, cannot be read or cannot be written raises :class:`StoreError` too
(the service turns it into a one-line startup error, exit 2).
"""
from __future__ import annotations

import json
import sqlite3
import threading
from pathlib import Path
from typing import Any

from .lifecycle import OPEN_STATES, AlarmChange


class StoreError(RuntimeError):
    """The alarm store cannot be opened, read or written; the message names the file."""

SCHEMA = """
CREATE TABLE IF NOT EXISTS changes (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    alarm_id TEXT NOT NULL,
    t REAL NOT NULL,
    state TEXT NOT NULL,
    change TEXT NOT NULL,            -- AlarmChange.to_json()
    published INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS changes_alarm ON changes (alarm_id, id);
CREATE INDEX IF NOT EXISTS changes_unpublished ON changes (published) WHERE published = 0;
CREATE TABLE IF NOT EXISTS alarms (
    alarm_id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    room TEXT NOT NULL,
    state TEXT NOT NULL,
    started REAL NOT NULL,
    created REAL NOT NULL,           -- time of its first change
    updated REAL NOT NULL,           -- time of its latest change
    latest INTEGER NOT NULL REFERENCES changes (id)
);
CREATE INDEX IF NOT EXISTS alarms_state ON alarms (state, room);
CREATE INDEX IF NOT EXISTS alarms_time ON alarms (updated, created);
"""


class AlarmStore:
    """``path=":memory:"`` for replays and tests; a file for the service."""

    def __init__(self, path: str | Path = ":memory:"):
        self.path = str(path)
        self._lock = threading.Lock()
        try:
            if self.path != ":memory:":
                Path(path).parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.executescript(SCHEMA)
            self._db.execute("PRAGMA quick_check").fetchone()
            self._db.execute("BEGIN IMMEDIATE")  # a file we may read but not write fails here, at start
            self._db.execute("ROLLBACK")
        except (sqlite3.Error, OSError) as exc:
            raise StoreError(f"alarm store {self.path}: {exc} (check that it is an eldercare alarms.db on a writable disk)") from None

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # ----------------------------------------------------------------- writes
    def record(self, change: AlarmChange) -> int:
        """Commit one change (and the alarm's latest state) to disk; returns the change's row id."""
        doc = json.dumps(change.to_json(), separators=(",", ":"))
        with self._lock:
            db = self._db
            try:
                db.execute("BEGIN IMMEDIATE")
                cid = db.execute("INSERT INTO changes (alarm_id, t, state, change) VALUES (?, ?, ?, ?)",
                                 (change.alarm_id, change.t, change.state, doc)).lastrowid
                db.execute("""INSERT INTO alarms (alarm_id, kind, room, state, started, created, updated, latest)
                              VALUES (?, ?, ?, ?, ?, ?, ?, ?)
                              ON CONFLICT (alarm_id) DO UPDATE SET state = excluded.state, updated = excluded.updated,
                                                                   latest = excluded.latest""",
                           (change.alarm_id, change.kind, change.room, change.state, change.started, change.t, change.t, cid))
                db.execute("COMMIT")
            except BaseException as exc:
                self._rollback()
                if isinstance(exc, (sqlite3.Error, OSError)):
                    raise StoreError(f"alarm store {self.path}: cannot write: {exc}") from exc
                raise
        return int(cid)

    def _rollback(self) -> None:
        """Undo an open transaction; SQLite may have rolled it back already (disk full): then
        there is nothing to undo, and the error that got us here is the one that counts."""
        try:
            if self._db.in_transaction:
                self._db.execute("ROLLBACK")
        except sqlite3.Error:
            pass

    def mark_published(self, change_id: int) -> None:
        with self._lock:
            try:
                self._db.execute("UPDATE changes SET published = 1 WHERE id = ?", (change_id,))
            except sqlite3.Error as exc:
                raise StoreError(f"alarm store {self.path}: cannot write: {exc}") from exc

    def writable(self) -> str | None:
        """None when a write goes through now, else SQLite's error (a probe that changes nothing durable)."""
        with self._lock:
            try:
                self._db.execute("BEGIN IMMEDIATE")
                self._db.execute("CREATE TABLE IF NOT EXISTS probe (x)")
                self._db.execute("INSERT INTO probe VALUES (1)")
                self._db.execute("DELETE FROM probe")
                self._db.execute("COMMIT")
                return None
            except sqlite3.Error as exc:
                self._rollback()
                return str(exc)

    # ------------------------------------------------------------------ reads
    def unpublished(self) -> list[tuple[int, AlarmChange]]:
        with self._lock:
            rows = self._db.execute("SELECT id, change FROM changes WHERE published = 0 ORDER BY id").fetchall()
        return [(cid, AlarmChange.from_json(json.loads(doc))) for cid, doc in rows]

    def open_alarms(self) -> list[tuple[int, AlarmChange]]:
        """The latest change of every open alarm, oldest first."""
        marks = ",".join("?" * len(OPEN_STATES))
        with self._lock:
            rows = self._db.execute(f"""SELECT c.id, c.change FROM alarms a JOIN changes c ON c.id = a.latest
                                        WHERE a.state IN ({marks}) ORDER BY a.created, a.alarm_id""", OPEN_STATES).fetchall()
        return [(cid, AlarmChange.from_json(json.loads(doc))) for cid, doc in rows]

    def alarm_count(self) -> int:
        with self._lock:
            return int(self._db.execute("SELECT COUNT(*) FROM alarms").fetchone()[0])

    def get(self, alarm_id: str) -> dict[str, Any] | None:
        """An alarm's latest change (plus ``created``), or None."""
        found = self.query(alarm_id=alarm_id, limit=1)
        return found[0] if found else None

    def query(self, *, state: str | None = None, room: str | None = None, kind: str | None = None, alarm_id: str | None = None,
              since: float | None = None, until: float | None = None, limit: int = 100) -> list[dict[str, Any]]:
        """Alarms (their latest change, newest first) active at some time in [since, until]."""
        where, args = [], []
        for col, value in (("a.state", state), ("a.room", room), ("a.kind", kind), ("a.alarm_id", alarm_id)):
            if value is not None:
                where.append(f"{col} = ?")
                args.append(value)
        if since is not None:
            where.append("a.updated >= ?")
            args.append(since)
        if until is not None:
            where.append("a.created <= ?")
            args.append(until)
        sql = ("SELECT a.created, c.change FROM alarms a JOIN changes c ON c.id = a.latest"
               + (" WHERE " + " AND ".join(where) if where else "") + " ORDER BY a.updated DESC, a.alarm_id LIMIT ?")
        with self._lock:
            rows = self._db.execute(sql, (*args, limit)).fetchall()
        return [{**json.loads(doc), "created": created} for created, doc in rows]

    def history(self, alarm_id: str) -> list[dict[str, Any]]:
        """Every change of one alarm, in order (empty when there is no such alarm)."""
        with self._lock:
            rows = self._db.execute("SELECT change FROM changes WHERE alarm_id = ? ORDER BY id", (alarm_id,)).fetchall()
        return [json.loads(doc) for (doc,) in rows]

