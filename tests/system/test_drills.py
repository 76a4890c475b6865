"""Fault drills on the process-level system (`eldercare demo`): what real homes do to it.

Each drill plays a fall and, while the person lies on the floor, does things to the running
processes: kill -9 each service in turn, restart the router, let a camera fail, feed garbage
to every key the services subscribe to.  Each fault must show in /status and /metrics (or, for
a dead process, in its endpoints going away) while it lasts; afterwards the fall is alarmed
once and notified once.
"""
import os
import re
import time

import httpx
import numpy as np
import pytest
import yaml

from helpers.key_owners import KeyOwners
from services.common import keys
from services.common.config import load_site
from services.common.messages import ServiceStatus, encode
from services.common.schema import AlarmEvent, CameraState, Tracks
from services.sim.scenario import load_scenario

pytestmark = pytest.mark.system

SUSPECTED = r"FALL ALARM suspected in room living .*\((fall-\S+)\)"
CONFIRMED = r">> FALL ALARM confirmed in room living .*\[scenario t=([\d.]+) s\].*\((fall-\S+)\)"


def eventually(predicate, timeout: float, interval: float = 0.1) -> bool:
    """Whether ``predicate()`` became true within ``timeout`` (a service restarting meanwhile counts as not yet)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if predicate():
                return True
        except (httpx.HTTPError, KeyError, TypeError, ValueError):
            pass
        time.sleep(interval)
    return False


def notified_once(demo, alarm_id: str) -> None:
    """One fall alarm in the history, one notification row, one console notification."""
    falls = demo.get("alarm", "/alarms?kind=fall").json()
    assert [(a["alarm_id"], a["state"]) for a in falls] == [(alarm_id, "confirmed")], falls
    rows = demo.get("notify", "/notifications").json()["notifications"]
    fall_rows = [r for r in rows if r["kind"] == "fall"]
    assert [(r["alarm_id"], r["channel"], r["state"]) for r in fall_rows] == [(alarm_id, "console", "sent")], rows
    assert demo.count(rf"notification: NOTIFY Family \[alarm {re.escape(alarm_id)}/") == 1, demo.output


def kill_and_see(demo, name: str, visible, restarts: int = 1) -> None:
    """kill -9 ``name``; ``visible()`` must become true while it is down; wait until it is back."""
    pid = demo.kill(name)
    demo.wait_line(rf"!! {name} stopped \(killed by SIGKILL\)", 10)
    assert eventually(lambda: not demo.answers(name), 5), f"{name} (pid {pid}) still answers after kill -9"
    assert eventually(visible, 8, 0.2), f"the loss of {name} did not show:\n{demo.output}"
    demo.wait_restarted(name, restarts, 45)


def test_kill_9_of_each_service_during_a_fall_still_alarms_and_notifies_once(demo_factory):
    demo = demo_factory("--dwell", "35", "--restart-delay", "2")
    _, _, m = demo.wait_line(SUSPECTED, 90)
    alarm_id = m.group(1)

    # a capture dies: the tracker's status and metrics show cam2's masks getting old, then it votes again
    def cam2_stale():
        cam = demo.status("tracker")["cameras"]["cam2"]
        age = demo.metric("tracker", "eldercare_tracker_camera_mask_age_seconds", camera="cam2")
        return cam["voting"] is False and cam["last_mask_age_s"] > 1.0 and age is not None and age > 1.0
    kill_and_see(demo, "capture-cam2", cam2_stale)
    assert eventually(lambda: demo.status("tracker")["cameras"]["cam2"]["voting"], 20, 0.2), "cam2 did not come back"

    # the tracker dies: the cameras see nobody subscribing to their masks
    skipped0 = demo.status("capture-cam1")["masks"]["skipped_no_subscribers"]
    kill_and_see(demo, "tracker", lambda: demo.status("capture-cam1")["masks"]["skipped_no_subscribers"] > skipped0)

    # notify and alarm die while the alarm is suspected; alarm restores it from its database
    kill_and_see(demo, "notify", lambda: True)
    kill_and_see(demo, "alarm", lambda: True)
    assert alarm_id in demo.status("alarm")["alarms"]["open"]

    _, _, c = demo.wait_line(CONFIRMED, 60)
    assert c.group(2) == alarm_id
    state = demo.state()
    assert float(c.group(1)) <= state["reached_floor"][0] + 35 + 5, demo.output
    demo.wait_line(rf"notification: NOTIFY Family \[alarm {re.escape(alarm_id)}/", 15)

    # after the notification (recorded as sent: a crash between a console send and its record sends it again,
    # by design: console and webhook are at-least-once): notify and alarm die again; nothing is sent twice
    assert eventually(lambda: [r["state"] for r in demo.get("notify", f"/notifications?alarm={alarm_id}").json()["notifications"]] == ["sent"], 10)
    kill_and_see(demo, "notify", lambda: True, restarts=2)
    kill_and_see(demo, "alarm", lambda: True, restarts=2)
    demo.wait_line(rf"FALL ALARM confirmed .*\({re.escape(alarm_id)}\) - republished", 15)  # alarm republishes open alarms at start
    assert eventually(lambda: demo.status("notify")["ready"], 10)
    time.sleep(3)  # time for a duplicate to show up, if there were one
    notified_once(demo, alarm_id)
    assert demo.interrupt() == 0, demo.output


def failing_camera_scenario(path, camera: str, start: float, end: float) -> str:
    """fall-forward with ``camera`` delivering no frames from ``start`` to ``end`` (scenario seconds)."""
    sc = load_scenario("fall-forward")
    doc = sc.model_dump(mode="json", exclude_none=True)
    for cam in doc["cameras"]:
        if cam["id"] == camera:
            cam["failures"] = [{"start": start, "end": end}]
    doc["name"] = "fall-forward-cam2-fails"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


def garbage(site: str, room: str, cameras: list[str]) -> dict[str, list[bytes]]:
    """For every key a service subscribes to: random bytes, a truncated envelope, a wrong kind, a future version."""
    rng = np.random.default_rng(7)
    wrong_kind = encode(ServiceStatus(service="x", instance="y", ready=True))
    future = encode(CameraState(room=room, camera=cameras[0])).replace(b'"v":1', b'"v":99', 1)
    common = [rng.bytes(n) for n in (1, 17, 300)] + [b"ECM\x01\x00\x00\xff\xff{", wrong_kind, future]
    out = {keys.masks(site, room, c): list(common) for c in cameras}
    out |= {keys.camera_state(site, room, c): list(common) + [encode(Tracks(room=room))] for c in cameras}
    out[keys.colour_models(site, room)] = list(common) + [encode(Tracks(room=room)).replace(b'"kind":"tracks"', b'"kind":"colour-models"')]
    out[keys.tracks(site, room)] = list(common) + [encode(Tracks(room=room, tracks=[{"id": 1, "x": "a", "y": 0, "z": 0}]))]
    out[keys.tracks(site, "kitchen")] = [encode(Tracks(room="kitchen", tracks=[{"id": 1, "x": 1.0, "y": 1.0, "z": 0.1}]))]
    out[keys.alarm(site, room, "fall-forged-1")] = list(common) + [encode(AlarmEvent(alarm_id="fall-forged-1", room=room, state="fallen"))]
    return out


def test_router_restart_camera_failure_and_garbage_during_a_fall_still_alarm_and_notify_once(demo_factory, tmp_path):
    scenario = failing_camera_scenario(tmp_path / "cam2-fails.yaml", "cam2", 14.0, 20.0)
    demo = demo_factory("--scenario", scenario, "--dwell", "25", "--restart-delay", "2")
    _, _, m = demo.wait_line(SUSPECTED, 90)
    alarm_id = m.group(1)
    state = demo.state()
    services = ["alarm", "notify", "tracker", "capture-cam1"]
    pids = {n: p["pid"] for n, p in state["processes"].items()}

    # the router dies: every service says so in /readyz, /status and /metrics until it is back
    def all_disconnected():
        return all(demo.get(n, "/readyz").status_code == 503 and not demo.status(n)["bus"]["connected"]
                   and demo.metric(n, "eldercare_bus_connected") == 0.0 for n in services)
    demo.kill("router")
    assert eventually(all_disconnected, 8, 0.2), demo.output
    reasons = demo.get("alarm", "/readyz").json()["reasons"]
    assert any("no Zenoh router reachable" in r for r in reasons), reasons
    demo.wait_restarted("router", 1, 20)
    assert eventually(lambda: all(demo.metric(n, "eldercare_bus_connected") == 1.0 for n in services), 30, 0.3), demo.output

    # cam2 fails (scenario 14-20 s): its capture reports it, the tracker stops counting on it
    demo.wait_scenario_t(15.0)

    def cam2_down():
        cam = demo.status("capture-cam2")["camera"]
        return (cam["state"] != "online" and demo.metric("capture-cam2", "eldercare_camera_state", state="online") == 0.0
                and demo.status("tracker")["cameras"]["cam2"]["voting"] is False)
    assert eventually(cam2_down, 5, 0.2), demo.status("capture-cam2")
    assert eventually(lambda: demo.status("capture-cam2")["camera"]["state"] == "online", 20, 0.3)

    # garbage on every subscribed key, each sent as the service whose key it is (the demo's bus is
    # authenticated, with the generated access control): counted as rejected, nobody stops
    bus = KeyOwners(load_site(state["site"]), state["router"], demo.run_dir / "bus" / "main" / "passwords")
    try:
        for key, payloads in garbage(state["site_id"], state["room"], state["cameras"]).items():
            for p in payloads:
                assert bus.publish(key, p)
                time.sleep(0.02)  # capture keeps only the latest few colour messages: a burst would overflow, not be rejected
    finally:
        bus.close()

    listeners = ("tracker", "alarm", "notify", "capture-cam1")

    def rejected_everywhere():
        return all((demo.metric(n, "eldercare_bus_rejected") or 0) >= 5 for n in listeners)
    assert eventually(rejected_everywhere, 10, 0.3), {n: demo.status(n)["bus"] for n in listeners}
    masks_sub = demo.status("tracker")["bus"]["subscriptions"][keys.all_masks(state["site_id"], state["room"])]
    assert any("bad magic" in r for r in masks_sub["rejected"]) and any("expected a 'masks' message" in r for r in masks_sub["rejected"]), masks_sub
    # tracks of a room the site does not have, sent as the living room's tracker: the router's access control drops them
    assert not demo.metric("alarm", "eldercare_alarm_input_rejected", reason="tracks: unknown room")
    assert {n: p["pid"] for n, p in demo.state()["processes"].items() if n != "router"} == {n: p for n, p in pids.items() if n != "router"}

    _, _, c = demo.wait_line(CONFIRMED, 60)
    assert c.group(2) == alarm_id
    assert float(c.group(1)) <= state["reached_floor"][0] + 25 + 5, demo.output
    demo.wait_line(rf"notification: NOTIFY Family \[alarm {re.escape(alarm_id)}/", 15)
    time.sleep(2)
    notified_once(demo, alarm_id)
    assert not any(e["alarm_id"] == "fall-forged-1" for e in demo.alarm_events())
    assert demo.interrupt() == 0, demo.output
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_a_fall_confirmed_while_notify_is_down_is_notified_once_it_is_back(demo_factory):
    demo = demo_factory("--dwell", "6", "--restart-delay", "9")
    _, _, m = demo.wait_line(SUSPECTED, 90)
    alarm_id = m.group(1)
    demo.kill("notify")
    demo.wait_line(CONFIRMED, 60)
    assert not demo.answers("notify"), "notify came back before the confirmation: the drill did not happen"
    demo.wait_restarted("notify", 1, 60)
    try:
        demo.wait_line(rf"notification: NOTIFY Family \[alarm {re.escape(alarm_id)}/", 8)
        notified_once(demo, alarm_id)  # notify caught up with the alarm service at start
    finally:
        assert demo.interrupt() == 0
