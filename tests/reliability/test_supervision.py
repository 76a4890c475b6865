"""Dead and stalled threads: restarted, counted, logged, and readiness tells the truth meanwhile."""
from __future__ import annotations

import ctypes
import threading
import time

from alarm.conftest import events, feed, peer, write_site  # noqa: F401 - fixtures
from alarm.streams import Person, fall
from helpers.inproc import ServerThread, wait_until
from services.alarm.service import AlarmService
from services.common import keys
from services.common.config import load_site
from services.common.workers import Supervisor, beat


def kill(thread: threading.Thread) -> None:
    """Kill a thread from outside, as a bug in C code or a stray SystemExit would."""
    n = ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread.ident), ctypes.py_object(SystemExit))
    assert n == 1


def test_a_worker_that_raises_is_restarted_counted_and_reported_until_it_runs_again():
    sup = Supervisor(stall_s=1.0, restart_delay_s=0.3, period_s=0.05)
    runs = []

    def flaky():
        runs.append(time.monotonic())
        if len(runs) < 3:
            raise RuntimeError(f"bug number {len(runs)}")
        while not sup.stopping.wait(0.05):
            beat()
    w = sup.spawn(flaky, "flaky", heartbeat=True)
    wait_until(lambda: any("worker flaky is dead" in r and "bug number 1" in r for r in sup.reasons()), timeout=2)
    wait_until(lambda: len(runs) == 3 and not sup.reasons(), timeout=5)
    assert runs[2] - runs[1] >= 0.55, "the second restart waits twice as long as the first"
    assert sup.stats()["flaky"] | {"last_beat_s": None} == {"state": "alive", "last_beat_s": None, "restarts": 2, "deaths": 2,
                                                            "last_error": "RuntimeError: bug number 2"}
    assert w.alive
    sup.stop()


def test_a_stalled_heartbeat_worker_is_reported_and_clears_when_it_beats_again():
    sup = Supervisor(stall_s=0.5, period_s=0.05)
    go = threading.Event()

    def stuck():
        beat()
        go.wait()  # a handler stuck on a lock, a read that never returns
        while not sup.stopping.wait(0.05):
            beat()
    sup.spawn(stuck, "stuck", heartbeat=True)
    wait_until(lambda: any("worker stuck is stalled" in r for r in sup.reasons()), timeout=3)
    go.set()
    wait_until(lambda: not sup.reasons(), timeout=3)
    sup.stop()


def test_a_killed_dispatcher_makes_readyz_503_then_it_is_restarted_and_a_fall_still_raises_an_alarm(write_site, peer, events, feed):  # noqa: F811
    svc = AlarmService(load_site(write_site(dwell_s=60.0)))
    svc.supervisor.restart_delay_s = 1.5  # long enough to see the 503 between the death and the restart
    with ServerThread(svc) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        key = keys.all_tracks("grandma-flat")
        wait_until(lambda: key in srv.get("/status").json()["bus"]["subscriptions"])
        worker = next(w for w in svc.supervisor.workers if w.name == f"bus-sub:{key}")
        kill(worker.thread)
        r = wait_until(lambda: (lambda r: r if r.status_code == 503 else None)(srv.get("/readyz")), timeout=5)
        assert any(f"worker bus-sub:{key} is dead" in reason and "SystemExit" in reason for reason in r.json()["reasons"]), r.json()
        wait_until(lambda: srv.get("/readyz").status_code == 200, timeout=10)
        st = srv.get("/status").json()
        assert st["workers"][f"bus-sub:{key}"]["restarts"] == 1 and st["workers"][f"bus-sub:{key}"]["state"] == "alive"
        assert st["bus"]["subscriptions"][key]["dispatcher"]["deaths"] == 1
        # the restarted dispatcher handles tracks again: a fall is suspected
        feed([Person(2, (2.5, 1.5), fall(at=0.5))], until=3.0)
        [sus] = wait_until(lambda: events.of("suspected"))
        assert sus.track_id == 2


def test_a_killed_tick_worker_is_restarted_and_reported_meanwhile(write_site):  # noqa: F811
    svc = AlarmService(load_site(write_site(dwell_s=60.0)))
    svc.supervisor.restart_delay_s = 1.5
    with ServerThread(svc) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        tick = next(w for w in svc.supervisor.workers if w.name == "tick")
        kill(tick.thread)
        r = wait_until(lambda: (lambda r: r if r.status_code == 503 else None)(srv.get("/readyz")), timeout=5)
        assert any("worker tick is dead" in reason for reason in r.json()["reasons"])
        wait_until(lambda: srv.get("/readyz").status_code == 200, timeout=10)
        assert srv.get("/status").json()["workers"]["tick"]["restarts"] == 1
