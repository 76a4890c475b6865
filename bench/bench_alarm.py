"""Alarm core and store costs: AlarmEngine.observe per tracker iteration, and committing a change.

    .venv/bin/python bench/bench_alarm.py [--people 4] [--seconds 120]

observe() runs once per tracker iteration per room (~15/s); a change is committed to SQLite
(WAL, synchronous=FULL) before it is published, so its latency bounds how fast an alarm goes out.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from alarm.streams import STANDING, Person, fall, make_site, stream  # noqa: E402
from services.alarm.engine import AlarmEngine  # noqa: E402
from services.alarm.lifecycle import AlarmChange  # noqa: E402
from services.alarm.store import AlarmStore  # noqa: E402


def percentiles(xs: list[float]) -> tuple[float, float, float]:
    xs = sorted(xs)
    return statistics.median(xs), xs[int(0.95 * (len(xs) - 1))], xs[-1]


def measure(people: int = 4, seconds: float = 120.0, commits: int = 200) -> dict:
    """observe() per iteration and store.record per change: median / p95 / max in ms."""
    crowd = [Person(i, (0.5 + 0.9 * i, 1.0 + 0.4 * i), [(0.0, STANDING)]) for i in range(people - 1)]
    crowd.append(Person(people, (4.0, 3.0), fall(at=5.0)))
    frames = stream(crowd, seconds)
    engine = AlarmEngine(make_site())
    times = []
    for f in frames:
        t0 = time.perf_counter()
        engine.observe("living", f.t, f.tracks, f.lost)
        times.append(time.perf_counter() - t0)
    out = {"people": people, "iterations": len(frames), "observe_ms": _ms(times)}
    with tempfile.TemporaryDirectory() as tmp:
        store = AlarmStore(Path(tmp) / "alarms.db")
        took = []
        for i in range(commits):
            c = AlarmChange(t=float(i), alarm_id=f"fall-living-x-{i}", kind="fall", state="suspected", room="living",
                            started=float(i), reason="bench", track_id=1, x=1.0, y=1.0, z=0.2)
            t0 = time.perf_counter()
            store.record(c)
            took.append(time.perf_counter() - t0)
    out.update(commits=commits, record_ms=_ms(took))
    return out


def _ms(xs: list[float]) -> dict:
    med, p95, worst = percentiles(xs)
    return {"median": round(med * 1e3, 4), "p95": round(p95 * 1e3, 4), "max": round(worst * 1e3, 3)}


def main(people: int, seconds: float) -> None:
    r = measure(people, seconds)
    o, c = r["observe_ms"], r["record_ms"]
    print(f"observe, {people} tracks, {r['iterations']} iterations: median {o['median'] * 1e3:.0f} us, p95 {o['p95'] * 1e3:.0f} us, max {o['max']:.2f} ms")
    print(f"store.record (WAL, synchronous=FULL), {r['commits']} changes: median {c['median']:.2f} ms, p95 {c['p95']:.2f} ms, max {c['max']:.2f} ms")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--people", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=120.0)
    a = ap.parse_args()
    main(a.people, a.seconds)
