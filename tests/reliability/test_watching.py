"""Someone is told when a room is not watched, over a real router: the alarm service's room-watch
rule (all cameras offline, tracker silent) and notify's watch on the alarm service, each with one
"not watching" message and one "watching again"; and the heartbeat to an outside monitor."""
from __future__ import annotations

import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from helpers.inproc import ServerThread, wait_until
from services.alarm.service import AlarmService
from services.common import keys
from services.common.config import load_site
from services.common.schema import CameraState, Tracks
from services.notify.service import NotifyService

from .conftest import service_site


class Monitor:
    """A push monitor (what Uptime Kuma or healthchecks.io are) on 127.0.0.1: counts the GETs."""

    def __init__(self):
        self.hits: list[float] = []
        monitor = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):
                monitor.hits.append(time.monotonic())
                self.send_response(200)
                self.end_headers()
                self.wfile.write(b"OK")

            def log_message(self, *args):
                pass
        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/api/push/abc?status=up"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def close(self):
        self.server.shutdown()
        self.server.server_close()


class House:
    """What the capture and tracker services of the site would publish: camera states and tracks."""

    def __init__(self, router, site):
        self.site = site
        self.bus = router.owners()  # each camera's state as its capture, each room's tracks as its tracker
        self.offline: set[tuple[str, str]] = set()
        self.silent: set[str] = set()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self.stop.wait(0.3):
            for room in self.site.rooms:
                for cam in room.cameras:
                    state = "offline" if (room.id, cam.id) in self.offline else "online"
                    self.bus.publish(keys.camera_state(self.site.site, room.id, cam.id),
                                     CameraState(room=room.id, camera=cam.id, state=state, fps=15.0))
                if room.id not in self.silent:
                    self.bus.publish(keys.tracks(self.site.site, room.id), Tracks(room=room.id))

    def close(self):
        self.stop.set()
        self.thread.join(5)
        self.bus.close()


@pytest.fixture
def monitor():
    m = Monitor()
    yield m
    m.close()


def rows(notify, alarm_id, purpose):
    return [r for r in notify.outbox.rows(alarm_id) if r.purpose == purpose and r.state == "dry-run"]


def test_a_room_with_every_camera_offline_is_told_once_and_watching_again_once_and_the_heartbeat_pauses(
        tmp_path, router, service_env, monitor):
    site = load_site(service_site(tmp_path, router, rules={"camera_offline": {"after_s": 1.0}},
                                  watching={"heartbeat_url": monitor.url, "heartbeat_period_s": 1.0, "tracker_silent_s": 5.0}))
    alarm, notify = AlarmService(site), NotifyService(site)
    house = House(router, site)
    try:
        with ServerThread(alarm) as asrv, ServerThread(notify):
            wait_until(lambda: asrv.get("/status").json()["watching"]["living"]["cameras"]["cam1"] == "online", timeout=20)
            wait_until(lambda: len(monitor.hits) >= 2, timeout=10)  # every room watched: the monitor hears from the box
            house.offline |= {("living", c.id) for c in site.room("living").cameras}
            aid = wait_until(lambda: asrv.get("/status").json()["watching"]["living"]["alarm"], timeout=10)
            [sms] = wait_until(lambda: rows(notify, aid, "alarm"), timeout=10)
            assert sms.text.startswith("eldercare is not watching Living room since ")
            assert "no camera online (cam1 offline, cam2 offline, cam3 offline, cam4 offline)" in sms.text
            assert asrv.get("/status").json()["watching"]["bedroom"]["watched"]
            paused = len(monitor.hits)
            time.sleep(2.5)
            assert len(monitor.hits) <= paused + 1, "no heartbeat while a room is not watched"
            house.offline.clear()
            [back] = wait_until(lambda: rows(notify, aid, "resolved"), timeout=10)
            assert back.text.startswith("eldercare is watching Living room again")
            wait_until(lambda: len(monitor.hits) >= paused + 3, timeout=10)
            assert asrv.get(f"/alarms/{aid}").json()["state"] == "resolved"
            assert [r.purpose for r in notify.outbox.rows(aid)] == ["alarm", "resolved"]  # one each
    finally:
        house.close()


def test_a_silent_tracker_makes_its_room_not_watched(tmp_path, router, service_env):
    site = load_site(service_site(tmp_path, router, watching={"tracker_silent_s": 5.0}))
    alarm = AlarmService(site)
    house = House(router, site)
    try:
        with ServerThread(alarm) as asrv:
            wait_until(lambda: asrv.get("/status").json()["watching"]["bedroom"]["cameras"]["cam1"] == "online", timeout=20)
            house.silent.add("bedroom")
            aid = wait_until(lambda: asrv.get("/status").json()["watching"]["bedroom"]["alarm"], timeout=15)
            got = asrv.get(f"/alarms/{aid}").json()
            assert got["kind"] == "not_watching" and got["state"] == "confirmed" and "its tracker sent nothing for" in got["reason"]
            assert asrv.get("/status").json()["watching"]["living"]["watched"]
            house.silent.clear()
            wait_until(lambda: asrv.get(f"/alarms/{aid}").json()["state"] == "resolved", timeout=10)
    finally:
        house.close()


def test_notify_tells_when_the_alarm_service_is_gone_and_when_it_is_back(tmp_path, router, service_env):
    site = load_site(service_site(tmp_path, router, watching={"alarm_gone_s": 5.0}))
    notify = NotifyService(site)
    with ServerThread(notify) as nsrv:
        wait_until(lambda: nsrv.get("/status").json()["notify"]["alarm_service"]["gone_for_s"] is not None, timeout=10)
        case = wait_until(lambda: notify._gone_case if notify._gone_case and rows(notify, notify._gone_case, "alarm") else None, timeout=15)
        [sms] = rows(notify, case, "alarm")
        assert sms.text.startswith("eldercare is not watching every room since ") and "the alarm service is not running" in sms.text
        alarm = AlarmService(site)
        with ServerThread(alarm):
            [back] = wait_until(lambda: rows(notify, case, "resolved"), timeout=15)
            assert back.text.startswith("eldercare is watching every room again")
        wait_until(lambda: nsrv.get("/status").json()["notify"]["alarm_service"]["alive"] == [], timeout=10)


def test_the_heartbeat_waits_for_notify_nobody_would_hear_of_a_fall_without_it(tmp_path, router, service_env, monitor):
    site = load_site(service_site(tmp_path, router, watching={"heartbeat_url": monitor.url, "heartbeat_period_s": 1.0}))
    alarm = AlarmService(site)
    house = House(router, site)
    try:
        with ServerThread(alarm) as asrv:
            wait_until(lambda: asrv.get("/status").json()["heartbeat"]["paused"] == "notify is not running (nobody would be told of a fall)",
                       timeout=20)
            time.sleep(2.0)
            assert monitor.hits == []
            with ServerThread(NotifyService(site)):
                wait_until(lambda: len(monitor.hits) >= 2, timeout=15)
                assert asrv.get("/status").json()["heartbeat"]["paused"] is None
    finally:
        house.close()


def test_the_heartbeat_pauses_while_notify_says_it_reached_nobody_of_an_alarm(tmp_path, router, service_env, monitor):
    """Notify running but every SMS and call of a confirmed fall failing (its /readyz and its status on
    the bus say so): the outside monitor stops hearing the heartbeat, so its owner is told."""
    site = load_site(service_site(tmp_path, router, watching={"heartbeat_url": monitor.url, "heartbeat_period_s": 1.0}))
    alarm, notify = AlarmService(site), NotifyService(site)
    house = House(router, site)
    try:
        with ServerThread(alarm) as asrv, ServerThread(notify):
            wait_until(lambda: len(monitor.hits) >= 2, timeout=20)
            untold = "nobody was reached of alarm fall-living-1 (fall, room living): 4 notification(s), none delivered"
            notify.readiness = lambda: [untold]
            wait_until(lambda: asrv.get("/status").json()["heartbeat"]["paused"] == f"notify is not ready: {untold}", timeout=10)
            hits = len(monitor.hits)
            time.sleep(2.5)
            assert len(monitor.hits) <= hits + 1  # one already on its way
            notify.readiness = lambda: []
            wait_until(lambda: len(monitor.hits) >= hits + 3, timeout=15)
    finally:
        house.close()
