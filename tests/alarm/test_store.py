"""The SQLite history: on disk before publishing, open alarms back after a restart, queries."""
import sqlite3
from pathlib import Path

from services.alarm.lifecycle import AlarmChange
from services.alarm.store import AlarmStore


def change(alarm_id="fall-living-1", state="suspected", t=100.0, room="living", kind="fall", **kw):
    return AlarmChange(t=t, alarm_id=alarm_id, kind=kind, state=state, room=room, reason="r", started=99.0, track_id=4, x=1.0, y=2.0, z=0.2, **kw)


def test_changes_are_on_disk_in_wal_mode_before_record_returns(tmp_path):
    store = AlarmStore(tmp_path / "alarms.db")
    store.record(change())
    other = sqlite3.connect(tmp_path / "alarms.db")  # another reader sees the committed change
    assert other.execute("SELECT alarm_id, state, published FROM changes").fetchall() == [("fall-living-1", "suspected", 0)]
    assert other.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_open_alarms_and_unpublished_changes_survive_reopening(tmp_path):
    store = AlarmStore(tmp_path / "alarms.db")
    a1 = store.record(change("a-1", "suspected", 1.0))
    store.mark_published(a1)
    store.record(change("a-1", "confirmed", 2.0))
    store.mark_published(store.record(change("b-2", "confirmed", 3.0, kind="zone", zone="front-door")))
    store.mark_published(store.record(change("b-2", "resolved", 4.0, kind="zone", zone="front-door", by="ana")))
    del store  # no close: as after kill -9
    again = AlarmStore(tmp_path / "alarms.db")
    assert [(c.alarm_id, c.state) for _, c in again.open_alarms()] == [("a-1", "confirmed")]
    assert [(c.alarm_id, c.state) for _, c in again.unpublished()] == [("a-1", "confirmed")]
    assert again.alarm_count() == 2
    assert [h["state"] for h in again.history("b-2")] == ["confirmed", "resolved"]
    assert again.history("b-2")[1]["by"] == "ana"


def test_query_filters_by_state_room_kind_and_time():
    store = AlarmStore()
    store.record(change("a", "suspected", 10.0))
    store.record(change("a", "confirmed", 70.0))
    store.record(change("b", "confirmed", 200.0, room="bedroom", kind="inactivity"))
    store.record(change("c", "suspected", 300.0))
    store.record(change("c", "cancelled", 305.0))
    ids = lambda **kw: [a["alarm_id"] for a in store.query(**kw)]  # noqa: E731
    assert ids() == ["c", "b", "a"]
    assert ids(state="confirmed") == ["b", "a"]
    assert ids(room="bedroom") == ["b"] and ids(kind="fall") == ["c", "a"]
    assert ids(since=100.0) == ["c", "b"]  # changed at or after 100
    assert ids(until=100.0) == ["a"]  # raised at or before 100
    assert ids(since=60.0, until=250.0) == ["b", "a"]
    assert ids(limit=1) == ["c"]
    a = store.get("a")
    assert a["state"] == "confirmed" and a["created"] == 10.0 and a["t"] == 70.0
    assert store.get("nope") is None


FULL_DISK = """
import resource, sys
from services.alarm.lifecycle import AlarmChange
from services.alarm.store import AlarmStore, StoreError
store = AlarmStore(sys.argv[1])
c = dict(alarm_id="a-1", kind="fall", room="living", started=1.0, reason="on the floor")
store.record(AlarmChange(state="suspected", t=1.0, **c))
resource.setrlimit(resource.RLIMIT_FSIZE, (0, resource.RLIM_INFINITY))  # the disk is full from here on
try:
    store.record(AlarmChange(state="confirmed", t=2.0, **c))
    print("NO ERROR")
except StoreError as exc:
    print("StoreError:", exc)
print("writable:", store.writable())
resource.setrlimit(resource.RLIMIT_FSIZE, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
store.record(AlarmChange(state="confirmed", t=3.0, **c))
print("history:", [h["state"] for h in store.history("a-1")], "writable:", store.writable())
"""


def test_a_write_on_a_full_disk_raises_the_disk_s_error_naming_the_file_not_the_rollback_s(tmp_path):
    """SQLite rolls the transaction back itself on an I/O error; the ROLLBACK after it used to raise
    "no transaction is active" and hide the real error."""
    import subprocess
    import sys
    db = tmp_path / "alarms.db"
    out = subprocess.run([sys.executable, "-c", FULL_DISK, str(db)], capture_output=True, text=True, timeout=60,
                         cwd=Path(__file__).resolve().parents[2]).stdout
    assert f"StoreError: alarm store {db}: cannot write: disk I/O error" in out, out
    assert "no transaction is active" not in out and "NO ERROR" not in out
    assert "writable: disk I/O error" in out
    assert "history: ['suspected', 'confirmed'] writable: None" in out  # the store works again once the disk has room
