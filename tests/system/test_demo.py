"""`make demo` as a user runs it: the whole system, a fall alarm on time, a clean Ctrl-C."""
import os
import re
import signal
import time

import pytest

from .demorun import alive, processes_mentioning

pytestmark = pytest.mark.system


def test_demo_shows_the_fall_alarm_within_dwell_plus_5_s_and_stops_cleanly_on_ctrl_c(demo_factory):
    demo = demo_factory()  # the defaults of `make demo`: fall-forward, 4 cameras, dwell 20 s
    _, _, dash = demo.wait_line(r"Dashboard: (http://127\.0\.0\.1:\d+/)", 90)
    state = demo.state()
    assert dash.group(1) == state["dashboard"]
    assert set(state["processes"]) == {"router", "alarm", "notify", "tracker", "capture-cam1", "capture-cam2", "capture-cam3", "capture-cam4"}
    reached, dwell = state["reached_floor"][0], state["dwell_s"]
    assert dwell == 20.0

    i, arrived, m = demo.wait_line(r">> FALL ALARM confirmed in room living .*\[scenario t=([\d.]+) s\].*\((fall-\S+)\)", reached + dwell + 60)
    alarm_id = m.group(2)
    t0 = demo.state()["scenario_t0"]
    assert t0 is not None
    # on the scenario clock (t = 0 when the first simulated camera played its first frame)
    assert float(m.group(1)) <= reached + dwell + 5.0, demo.output
    assert arrived - t0 <= reached + dwell + 5.0, demo.output
    # the dwell counts from the first sample below the floor threshold, which the falling torso
    # crosses up to ~0.5 s before the simulator's "reached floor" (the end of the fall), and the
    # demo's scenario clock is an estimate over cameras started up to ~0.5 s apart
    assert float(m.group(1)) >= reached + dwell - 2.0, "confirmed before the dwell was over"

    demo.wait_line(rf"notification: NOTIFY Family \[alarm {re.escape(alarm_id)}/", 15, after=i - 1)
    alarms = demo.get("alarm", "/alarms?kind=fall").json()
    assert [(a["alarm_id"], a["state"]) for a in alarms] == [(alarm_id, "confirmed")]
    rows = demo.get("notify", f"/notifications?alarm={alarm_id}").json()["notifications"]
    assert len(rows) == 1 and rows[0]["channel"] == "console"

    pids = [p["pid"] for p in demo.state()["processes"].values()]
    started = time.monotonic()
    assert demo.interrupt() == 0, demo.output
    assert time.monotonic() - started < 30
    demo.wait_line(r"^stopped in [\d.]+ s(?: \([^)]*\))?: 1 fall alarm\(s\) confirmed, 1 console notification", 5)  # (a SIGKILL note on a loaded machine)
    assert not processes_mentioning(str(demo.run_dir)), "child processes outlived the demo"
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_a_killed_demo_takes_its_processes_with_it(demo_factory):
    demo = demo_factory("--cameras", "cam1", "cam2")
    demo.wait_line(r"Ctrl-C stops everything", 90)
    names = {p["pid"]: name for name, p in demo.state()["processes"].items()}
    pids = list(names)
    assert len(pids) == 6 and all(pids)
    demo.proc.kill()  # SIGKILL: the supervisor cannot stop anything itself
    demo.proc.wait(10)
    deadline = time.monotonic() + 30  # each child shuts down on its SIGTERM, or ends itself 8 s later if its stop hangs or never begins (stopping.py)
    while any(map(alive, pids)) and time.monotonic() < deadline:
        time.sleep(0.2)
    orphans = [p for p in pids if alive(p)]
    for pid in orphans:  # a failing test cleans up after the demo it killed
        os.kill(pid, signal.SIGKILL)
    assert not orphans, f"children outlived a killed demo by 30 s: {[names[p] for p in orphans]}"
    assert not processes_mentioning(str(demo.run_dir))


def test_exit_on_alarm_exits_1_when_the_duration_ends_without_a_fall_alarm(demo_factory):
    demo = demo_factory("--scenario", "walk", "--cameras", "cam1", "cam2", "--exit-on-alarm", "--duration", "10")
    demo.wait_line(r"the scenario has no fall: no fall alarm is expected", 60)
    assert demo.proc.wait(60) == 1, demo.output
    demo.wait_line(r"--duration 10 s is over: stopping", 5)
    demo.wait_line(r"^stopped in [\d.]+ s(?: \([^)]*\))?: 0 fall alarm\(s\) confirmed", 5)
