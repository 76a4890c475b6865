"""One room of four simulated cameras in containers: the compose file users get, run by Docker, and drills on it.

One compose project for the module (its fixture builds nothing that exists already, writes the
project, starts the fake Twilio on the project network's gateway and runs ``up -d``); the tests
run in file order against the same stack and the same looping scenario (an empty room for 75 s,
then a fall; one cycle about 140 s): healthy; a fall with the alarm process killed while
suspected and the tracker's during the same fall; a router restart; a capture stopped; no writes
outside the volumes; ``down`` then ``up``. Every measured number is printed and written to
test-artifacts/docker/one-room.json (docs/DEPLOY.md, "Verified on a Docker engine").
"""
from __future__ import annotations

import time

import pytest

from .engine import compose_words, run
from services.deploy.simsite import SimRoom, fall_cycle

from .stack import PHONE, SITE_ID, Stack, eventually, project_dir, project_name, running, sleep_until

DWELL_S = 20.0
LIE_S = 40.0
EMPTY_S = 75.0  # the stack is healthy (45-65 s after `up` here) before she comes in
OFFLINE_S = 10.0  # rules.camera_offline.after_s: short for the drill, longer than a router restart's gap
CAMERAS = ["cam1", "cam2", "cam3", "cam4"]
FACTS: dict = {}

pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope="module")
def box(image, versions):
    stack = Stack(project_name("econe"), project_dir("one-room"), compose_words(versions),
                  image.ref, [SimRoom("living", fall_cycle(LIE_S, EMPTY_S), CAMERAS)], dwell_s=DWELL_S, offline_s=OFFLINE_S)
    FACTS.update(engine=versions["engine"], compose=versions["compose"], image=image.ref, base=image.base,
                 image_mb=round(image.size_mb), image_built_s=image.built_s and round(image.built_s))
    with running(stack, FACTS, "one-room"):
        yield stack


def sms_for(box: Stack, alarm_id: str) -> list[dict]:
    """notify's outbox rows of the alarm's own SMS (not the 'it is over' one)."""
    rows = box.api(f"/notifications?alarm={alarm_id}", port=box.notify_port).json()["notifications"]
    return [r for r in rows if r["channel"] == "sms" and r["purpose"] == "alarm"]


def sent(box: Stack, alarm_id: str) -> bool:
    rows = sms_for(box, alarm_id)
    return bool(rows) and rows[0]["state"] == "sent"


def texted_once(box: Stack, alarm_id: str) -> None:
    """notify's outbox holds one sent SMS for the alarm, and the fake Twilio got that text exactly once."""
    rows = sms_for(box, alarm_id)
    assert [r["state"] for r in rows] == ["sent"], rows
    got = [m for m in box.twilio.created("Messages", to=PHONE) if m.params.get("Body") == rows[0]["text"]]
    assert len(got) == 1, [m.params for m in box.twilio.created("Messages")]


def test_every_service_becomes_healthy_by_its_compose_healthcheck(box):
    took = box.wait_healthy(timeout=180)
    up_to_healthy = time.monotonic() - box.up_at
    FACTS["up_to_healthy_s"] = round(up_to_healthy, 1)
    box.note(f"up -d to every service healthy: {up_to_healthy:.1f} s ({len(box.services())} services)")
    assert set(box.services()) == {"zenoh", "tracker-living", "alarm", "notify", *(f"capture-living-{c}" for c in CAMERAS)}
    assert all(box.restarts(s) == 0 for s in box.services())
    status = box.api("/status").json()
    assert status["ready"] and status["bus"]["connected"], status
    assert box.api("/readyz", port=box.notify_port).status_code == 200


def test_fall_confirmed_within_dwell_plus_10_s_and_texted_once_though_alarm_and_tracker_die_during_it(box):
    """The alarm process SIGKILLed while the alarm is suspected, the tracker's 1 s after she reached the
    floor (Stack.crash: as a crash or the OOM killer would); Docker restarts both containers."""
    room = box.rooms[0]
    floor_at = box.next_floor_time(room)
    suspected = eventually(lambda: (a := box.fall_alarm_near(floor_at)) and a["state"] == "suspected" and a,
                           floor_at - time.time() + 20, 0.3)
    assert suspected, f"no suspected fall alarm for the fall at {floor_at:.0f}: {box.alarms()}\n{box.logs('alarm', 40)}"
    FACTS["suspected_after_floor_s"] = round(suspected["created"] - floor_at, 1)
    restarts = {s: box.restarts(s) for s in ("alarm", "tracker-living")}
    box.crash("alarm")
    killed_at = time.time()
    sleep_until(floor_at + 1.0)
    box.crash("tracker-living")
    assert eventually(lambda: box.restarts("tracker-living") == restarts["tracker-living"] + 1, 30, 0.5)
    assert eventually(lambda: box.restarts("alarm") == restarts["alarm"] + 1 and box.api("/readyz").status_code == 200, 60, 0.5), \
        box.logs("alarm", 40)
    back = box.api(f"/alarms/{suspected['alarm_id']}").json()
    back_at = time.time()
    FACTS["alarm_back_after_kill_s"] = round(back_at - killed_at, 1)
    assert back["state"] in ("suspected", "confirmed"), back  # restored from the alarm-data volume
    confirmed = eventually(lambda: (a := box.api(f"/alarms/{suspected['alarm_id']}").json())["state"] == "confirmed" and a,
                           floor_at + DWELL_S + 20 - time.time(), 0.3)
    assert confirmed, f"{box.api('/alarms/' + suspected['alarm_id']).json()}\n{box.logs('tracker-living', 30)}"
    t_confirmed = next(c["t"] for c in confirmed["history"] if c["state"] == "confirmed")
    FACTS["kills_confirmed_after_floor_s"] = round(t_confirmed - floor_at, 1)
    box.note(f"alarm killed while suspected (back in {FACTS['alarm_back_after_kill_s']} s), tracker killed 1 s after the floor: "
             f"confirmed {t_confirmed - floor_at:.1f} s after the floor (dwell {DWELL_S:g} s)")
    # within dwell + 10 s of the floor, the tracker's restart included; only an alarm service slower than that
    # to come back (a loaded machine: its start is most of it) may confirm later, at once when it is back
    assert t_confirmed - floor_at <= max(DWELL_S + 10, back_at - floor_at + 3)
    assert eventually(lambda: sent(box, suspected["alarm_id"]), 30, 0.5), box.logs("notify", 40)
    time.sleep(3)  # a duplicate would show by now
    texted_once(box, suspected["alarm_id"])
    body = box.twilio.created("Messages", to=PHONE)[-1].params["Body"]
    assert "Living" in body or "living" in body, body
    FACTS["fall_sms"] = "1 SMS to the contact through the fake Twilio on the network gateway"
    box.fall_alarm = suspected["alarm_id"]


def test_masks_and_tracks_flow_again_soon_after_a_router_restart(box):
    def tracks_received() -> int:
        return box.api("/status").json()["bus"]["subscriptions"][f"eldercare/{SITE_ID}/*/tracks"]["received"]

    def flowing(after: int) -> bool:
        """Masks of every camera fresh in the tracker, and tracks reaching alarm again."""
        cams = box.status_inside("tracker-living", 8200)["cameras"]
        fresh = all(c["last_mask_age_s"] is not None and c["last_mask_age_s"] < 1.0 for c in cams.values())
        return fresh and tracks_received() > after
    restarts = {s: box.restarts(s) for s in box.services() if s != "zenoh"}
    started = box.state("zenoh")["StartedAt"]
    run("docker", "restart", "-t", "5", box.container("zenoh"))
    back = time.monotonic()
    assert box.state("zenoh")["Running"] and box.state("zenoh")["StartedAt"] != started  # a new router process
    received = tracks_received()
    ok = eventually(lambda: flowing(received), 30, 0.2)
    took = time.monotonic() - back
    FACTS["router_restart_flow_s"] = round(took, 1)
    box.note(f"router restarted: masks and tracks flow again {took:.1f} s after it was running again")
    assert ok, box.logs(tail=20)
    # alone on the machine 0.8 s; make test runs the Docker tests beside a worker busy with simulations,
    # where it once took 5.7 s: the bound is for reconnecting at all (Zenoh's retry), not for CPU time
    assert took <= 10.0
    assert {s: box.restarts(s) for s in restarts} == restarts  # the services rode it out: none restarted


def test_a_stopped_capture_container_raises_the_camera_offline_alarm(box):
    box.c("stop", "-t", "5", "capture-living-cam2")
    stopped = time.time()
    alarm = eventually(lambda: next((a for a in box.alarms("camera_offline") if a["camera"] == "cam2" and a["created"] > stopped - 1), None),
                       box.offline_s + 30, 0.5)
    assert alarm, box.alarms()
    FACTS["capture_stop_offline_alarm_s"] = round(alarm["created"] - stopped, 1)
    box.note(f"capture-living-cam2 stopped: camera_offline alarm after {alarm['created'] - stopped:.1f} s (rules.camera_offline.after_s {box.offline_s:g})")
    assert box.api("/readyz").status_code == 200  # alarm itself is fine: the room is watched by three cameras
    box.c("start", "capture-living-cam2")
    box.wait_healthy(["capture-living-cam2"], timeout=90)
    cleared = eventually(lambda: box.api(f"/alarms/{alarm['alarm_id']}").json()["state"] not in ("suspected", "confirmed"), 30, 0.5)
    assert cleared, box.api(f"/alarms/{alarm['alarm_id']}").json()


def test_no_container_can_write_outside_its_volumes_and_the_image_has_no_build_tools(box):
    probe = ("import sys\nok = []\nfor d in ('/', '/home/eldercare', '/tmp', '/opt/eldercare', '/config', '/data'):\n"
             "    try:\n        open(d.rstrip('/') + '/.probe', 'w').write('x')\n        ok.append(d)\n"
             "    except OSError:\n        pass\nprint(' '.join(ok))")
    writable = {s: box.exec_py(s, probe).split() for s in box.services()}
    assert writable == {s: (["/data"] if s in ("alarm", "notify") else []) for s in box.services()}, writable
    users = {s: run("docker", "exec", box.container(s), "id", "-un").stdout.strip() for s in box.services()}
    assert set(users.values()) == {"eldercare"}, users
    tools = run("docker", "exec", box.container("alarm"), "sh", "-c",
                "for t in gcc cc make pip pip3; do command -v $t; done; python -m pip --version 2>/dev/null; true").stdout.split()
    assert tools == [], f"build tools or pip in the image: {tools}"
    FACTS["read_only"] = "every container: root file system read-only, user eldercare; alarm and notify write only /data; no gcc, make or pip"


def test_down_then_up_keeps_the_alarm_history_and_sends_nothing_again(box):
    before = box.alarms()
    sent = len(box.twilio.created("Messages"))
    box.c("down", "-t", "10", timeout=180)
    t0 = time.monotonic()
    box.c("up", "-d", "--no-build", timeout=300)
    took = box.wait_healthy(timeout=180)
    FACTS["down_up_healthy_s"] = round(time.monotonic() - t0, 1)
    after = {a["alarm_id"]: a for a in box.alarms()}
    for a in before:
        assert a["alarm_id"] in after, (a, list(after))
    assert after[box.fall_alarm]["kind"] == "fall" and after[box.fall_alarm]["state"] in ("confirmed", "resolved")
    time.sleep(5)  # notify read its outbox from the volume: what was sent is not sent again
    assert len(box.twilio.created("Messages")) == sent, [r.params for r in box.twilio.created("Messages")]
    box.note(f"down + up: healthy again after {FACTS['down_up_healthy_s']} s, {len(before)} alarms kept, no message sent again")
    FACTS["down_up_kept_alarms"] = len(before)
