"""The alarm service on a real router: bad input is counted and dropped; kill -9 loses nothing."""
import dataclasses
import json
import signal
import struct
import threading
import time

import httpx
import numpy as np
import yaml

from helpers.inproc import ServerThread, wait_until
from helpers.procs import eldercare, stop, wait_port
from services.alarm.service import AlarmService
from services.common import keys
from services.common.config import load_site
from services.common.messages import encode
from services.common.schema import CameraState

from .conftest import tracks_message
from .streams import LYING, STANDING, Frame, Person, fall, stream

KEY = keys.tracks("grandma-flat", "living")


def with_header(msg, **changes) -> bytes:
    """Re-encode a message with header fields changed (what a newer or broken sender would send)."""
    raw = encode(msg)
    hlen = struct.unpack_from(">I", raw, 4)[0]
    header = json.loads(raw[8:8 + hlen])
    header.update({k: v for k, v in changes.items() if k != "body"})
    header["body"].update(changes.get("body", {}))
    head = json.dumps(header).encode()  # allow_nan: a NaN goes out as the token NaN
    return raw[:4] + struct.pack(">I", len(head)) + head + raw[8 + hlen:]


def test_malformed_and_unknown_version_tracks_are_counted_and_dropped_and_the_service_goes_on(write_site, router, peer, events, feed):
    svc = AlarmService(load_site(write_site(dwell_s=60.0)))
    with ServerThread(svc) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        good = tracks_message("living", 1, Frame(0.0, [Person(1, (2.5, 1.5), [(0, STANDING)]).at(0.0, np.random.default_rng())]), time.time())
        nan = good.tracks[0] | {"z": float("nan")}
        for payload in (b"not a message at all", with_header(good, v=2), with_header(good, body={"tracks": [nan]}),
                        with_header(good, body={"tracks": [good.tracks[0] | {"id": "seven"}]})):
            peer.publish(KEY, payload)
        peer.publish(keys.tracks("grandma-flat", "attic"), good)  # a room the site lacks: no user may put it, the router drops it
        peer.publish(KEY, dataclasses.replace(good, room="attic"))  # the living room's tracker says another room
        sub = lambda: srv.get("/status").json()["bus"]["subscriptions"][keys.all_tracks("grandma-flat")]  # noqa: E731
        wait_until(lambda: sum(sub()["rejected"].values()) == 4)  # the string id is a decode error now (typed fields)
        wait_until(lambda: sum(srv.get("/status").json()["inputs"]["rejected"].values()) == 1)
        rejected = sub()["rejected"]
        assert any("schema version 2 is not supported" in r for r in rejected), rejected
        assert srv.get("/status").json()["inputs"]["rejected"] == {"tracks: room differs from its key": 1}
        svc._on_tracks(keys.tracks("grandma-flat", "attic"), good)  # what a bus without access control would deliver
        assert srv.get("/status").json()["inputs"]["rejected"]["tracks: unknown room"] == 1
        assert 'eldercare_bus_rejected_total{instance="main",service="alarm"} 4.0' in srv.get("/metrics").text
        assert sub()["handler_errors"] == 0
        # still running: a fall right after is suspected
        feed([Person(2, (2.5, 1.5), fall(at=0.5))], until=3.0)
        [sus] = wait_until(lambda: events.of("suspected"))
        assert sus.track_id == 2 and sus.room == "living"
        assert srv.get("/livez").status_code == 200


def test_sigkill_between_suspected_and_confirmed_confirms_on_time_exactly_once(write_site, peer, events, feed):
    dwell = 8.0
    site_file = write_site(dwell_s=dwell)
    port = load_site(site_file).services.alarm.port
    url = f"http://127.0.0.1:{port}"

    def start():
        proc = eldercare("alarm", "--site", str(site_file))
        wait_port(port, 20)
        wait_until(lambda: httpx.get(url + "/readyz").status_code == 200)
        return proc

    proc = start()
    try:
        feed([Person(5, (2.5, 1.5), fall(at=1.0, z_to=LYING))], until=dwell + 12.0)
        [sus] = wait_until(lambda: events.of("suspected"), timeout=10)
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
        killed_at = time.time()
        assert killed_at < sus.started_ns / 1e9 + dwell - 4.0, "the kill came too late to test anything"
        proc = start()
        [conf] = wait_until(lambda: events.of("confirmed"), timeout=dwell + 5)
        assert conf.alarm_id == sus.alarm_id and conf.track_id == 5
        assert abs(conf.t_ns - (sus.started_ns + dwell * 1e9)) / 1e9 < 1.0
        time.sleep(1.5)
        assert len(events.of("confirmed")) == 1
        assert len(events.of("suspected")) == 2  # raised, and republished once after the restart
        detail = httpx.get(f"{url}/alarms/{sus.alarm_id}").json()
        assert [h["state"] for h in detail["history"]] == ["suspected", "confirmed"]
    finally:
        stop(proc)


def test_a_change_made_while_the_router_is_down_is_stored_and_published_when_it_is_back(write_site, router, events):
    svc = AlarmService(load_site(write_site()))
    with ServerThread(svc) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        router.stop(signal.SIGKILL)
        wait_until(lambda: not svc.bus.connected())
        t0 = time.time()
        for f in stream([Person(1, (2.5, 1.5), fall(at=0.5))], until=3.0):
            svc.observe("living", t0 + f.t, f.tracks, f.lost)
        [alarm] = svc.engine.open_alarms()
        assert [c.state for _, c in svc.store.unpublished()] == ["suspected"]  # on disk, not yet out
        router.start()
        [ev] = wait_until(lambda: events.of("suspected"), timeout=30)
        assert ev.alarm_id == alarm.alarm_id
        wait_until(lambda: svc.store.unpublished() == [])


def test_a_router_outage_longer_than_the_camera_timeout_raises_no_camera_offline(write_site, router, peer):
    """The service hears no camera while it has no router: that is not every camera going offline
    (the engine counts camera silence only from when it hears again)."""
    path = write_site()
    data = yaml.safe_load(path.read_text())
    data["rules"]["camera_offline"] = {"after_s": 1.5}
    path.write_text(yaml.safe_dump(data))
    site = load_site(path)
    cams = [(r.id, c.id) for r in site.rooms for c in r.cameras]
    stop_reports = threading.Event()

    def report():  # every capture of the site says "online" twice a second, as long as a router carries it
        while not stop_reports.wait(0.5):
            for room, cam in cams:
                peer.publish(keys.camera_state(site.site, room, cam), CameraState(room=room, camera=cam, state="online"))
    reporter = threading.Thread(target=report, daemon=True)
    reporter.start()
    svc = AlarmService(site)
    try:
        with ServerThread(svc) as srv:
            wait_until(lambda: srv.get("/readyz").status_code == 200)
            time.sleep(1.0)
            router.stop(signal.SIGKILL)
            wait_until(lambda: not svc.bus.connected())
            time.sleep(3.0)  # twice the camera timeout without a router
            router.start()
            wait_until(lambda: svc.bus.connected(), timeout=30)
            time.sleep(2.0)  # the captures report again: longer than the timeout after the router is back
            assert svc.store.query(kind="camera_offline") == [], "a camera_offline alarm was raised (and resolved) over the outage"
    finally:
        stop_reports.set()
        reporter.join(2)
