"""The capture service against real sources: an MJPEG camera and an RTSP camera on 127.0.0.1 that
die and come back, cameras that never answer, corrupt frames, bad URIs; a real Zenoh router."""
import threading
import time

import pytest

from capture.scenes import Person, Room
from helpers.inproc import ServerThread, wait_until
from helpers.mjpeg_server import MjpegServer
from helpers.procs import free_port
from helpers.rtsp_camera import RtspCamera
from services.capture.service import CaptureService
from services.common import keys
from services.common.bus import Bus
from services.common.schema import CameraState, Masks


class Listener:
    """A separate bus session that records the masks and camera states of one camera (as the room's tracker)."""

    def __init__(self, router):
        self.bus = Bus(router.bus_config("tracker.living"), "listener").open()
        self.masks: list[tuple[float, Masks]] = []
        self.states: list[CameraState] = []
        self.lock = threading.Lock()
        self.bus.subscribe(keys.masks("test", "living", "cam1"), self._on_masks, Masks)
        self.bus.subscribe(keys.camera_state("test", "living", "cam1"), lambda k, m: self.states.append(m), CameraState)

    def _on_masks(self, key, msg):
        with self.lock:
            self.masks.append((time.monotonic(), msg))

    def masks_since(self, t: float) -> int:
        with self.lock:
            return sum(1 for at, _ in self.masks if at >= t)

    def close(self):
        self.bus.close()


def walking_frames():
    room = Room()
    return lambda i: room.render([Person(x=40 + (2 * i) % 240, y=215)])[0]


@pytest.mark.parametrize("camera", [MjpegServer, RtspCamera], ids=["mjpeg", "rtsp"])
def test_masks_stop_when_the_camera_dies_and_flow_again_within_5_s_of_its_return(router, make_site, camera):
    cam = camera(walking_frames(), fps=15).start()
    site, _ = make_site(cam.url)
    svc = CaptureService(site, "living", "cam1", port=free_port())
    listener = Listener(router)
    try:
        with ServerThread(svc) as srv:
            wait_until(lambda: listener.masks_since(0) > 10, timeout=20)
            assert srv.get("/readyz").status_code == 200
            assert srv.get("/status").json()["camera"]["state"] == "online"

            cam.stop()  # the camera dies
            died = time.monotonic()
            st = wait_until(lambda: (lambda s: s if s["camera"]["state"] == "offline" else None)(srv.get("/status").json()), timeout=10)
            assert "127.0.0.1" in st["camera"]["reason"]
            r = srv.get("/readyz")
            assert r.status_code == 503 and "camera cam1: offline" in r.json()["reasons"][0]
            wait_until(lambda: any(s.state == "offline" for s in listener.states), timeout=5)
            assert 'eldercare_camera_state{camera="cam1",room="living",state="offline"} 1.0' in srv.get("/metrics").text
            quiet = time.monotonic()
            time.sleep(0.5)
            assert listener.masks_since(quiet) == 0

            cam.start()  # back on the same port
            back = time.monotonic()
            wait_until(lambda: listener.masks_since(back) > 0, timeout=5)
            flowing = time.monotonic() - back
            wait_until(lambda: srv.get("/readyz").status_code == 200, timeout=5)
            wait_until(lambda: listener.states[-1].state == "online", timeout=5)
            status = srv.get("/status").json()
            assert status["camera"]["reconnects"] >= 1
            metrics = srv.get("/metrics").text
            for name in ("eldercare_capture_fps", "eldercare_capture_frames_dropped_total", "eldercare_capture_reconnects_total",
                         "eldercare_capture_last_frame_age_seconds", "eldercare_capture_bytes_published_total"):
                assert name in metrics
            print(f"camera died at +0 s; masks again {flowing:.2f} s after it came back (total outage {time.monotonic() - died:.1f} s)")
    finally:
        listener.close()
        cam.stop()


@pytest.mark.parametrize("source, problem", [
    ("ftp://192.0.2.1/cam", "unknown source scheme 'ftp'"),
    ("/nonexistent/cam.mp4", "no such file"),
    ("SILENT", "did not answer within 1 s"),
    ("HTML", "not an MJPEG stream"),
])
def test_bad_sources_are_reported_by_name_and_the_service_keeps_retrying(router, make_site, source, problem):
    silent = MjpegServer(lambda i: None, mode="silent" if source == "SILENT" else "html").start()
    uri = silent.url if source in ("SILENT", "HTML") else source
    site, _ = make_site(uri)
    svc = CaptureService(site, "living", "cam1", port=free_port())
    try:
        with ServerThread(svc) as srv:
            r = wait_until(lambda: (lambda r: r if problem in r.text else None)(srv.get("/readyz")), timeout=10)
            assert r.status_code == 503 and "camera cam1: offline" in r.text
            opens = svc.feed.opens
            wait_until(lambda: svc.feed.opens >= opens + 2, timeout=10)  # still retrying
            assert srv.get("/livez").status_code == 200
    finally:
        silent.stop()


def test_corrupt_frames_are_counted_and_skipped_while_good_ones_flow(router, make_site):
    cam = MjpegServer(walking_frames(), fps=20, mode="corrupt", corrupt_every=4).start()
    site, _ = make_site(cam.url)
    svc = CaptureService(site, "living", "cam1", port=free_port())
    listener = Listener(router)
    try:
        with ServerThread(svc) as srv:
            wait_until(lambda: listener.masks_since(0) > 10 and svc.feed.corrupt >= 3, timeout=15)
            st = srv.get("/status").json()["camera"]
            assert st["state"] == "online" and st["frames_corrupt"] >= 3
            assert "corrupt frame" in st["last_error"] and "127.0.0.1" in st["last_error"]
    finally:
        listener.close()
        cam.stop()


def test_a_camera_that_stops_sending_is_detected_as_stalled_and_reopened(router, make_site):
    cam = MjpegServer(walking_frames(), fps=15).start()
    site, _ = make_site(cam.url)
    svc = CaptureService(site, "living", "cam1", port=free_port())
    try:
        with ServerThread(svc) as srv:
            wait_until(lambda: svc.feed.state == "online", timeout=10)
            cam.fps = 0.2  # the stream goes on, but a frame only every 5 s: longer than the 1 s stall timeout
            wait_until(lambda: svc.feed.state != "online", timeout=10)
            assert "no data for 1 s" in svc.feed.reason or "stalled" in svc.feed.reason
            cam.fps = 15
            wait_until(lambda: svc.feed.state == "online" and svc.feed.reconnects >= 1, timeout=15)
            assert srv.get("/readyz").status_code == 200
    finally:
        cam.stop()


def _offline_while(router, make_site, frame, capture, settle_s, fault, reason):
    """A camera serving ``frame(i)`` to a capture service (``capture``: its parameters) is online and stays so
    for ``settle_s``; with ``fault(True)`` it goes offline for ``reason`` (its masks stop, as a dead camera's:
    the tracker goes on without it; the state reaches the bus; /readyz 503); with ``fault(False)`` online, masks again."""
    cam = MjpegServer(frame, fps=15).start()
    site, _ = make_site(cam.url, capture=capture)
    svc = CaptureService(site, "living", "cam1", port=free_port())
    listener = Listener(router)
    try:
        with ServerThread(svc) as srv:
            wait_until(lambda: svc.feed.state == "online", timeout=10)
            time.sleep(settle_s)
            assert svc.feed.state == "online", svc.feed.reason
            fault(True)
            wait_until(lambda: svc.feed.state == "offline", timeout=10)
            assert svc.feed.reason.startswith(reason), svc.feed.reason
            since = time.monotonic()
            time.sleep(1.0)
            assert listener.masks_since(since + 0.2) == 0
            wait_until(lambda: any(m.state == "offline" and m.reason.startswith(reason) for m in listener.states), timeout=10)
            assert srv.get("/readyz").status_code == 503
            fault(False)
            wait_until(lambda: svc.feed.state == "online", timeout=10)
            back = time.monotonic()
            wait_until(lambda: listener.masks_since(back) > 3, timeout=10)
    finally:
        listener.close()
        cam.stop()


def test_a_camera_that_sends_the_same_image_over_and_over_is_offline_until_it_changes(router, make_site):
    """A hung encoder or driver can go on sending its last frame: frames arrive, nothing is seen. Every
    frame the same image to the last pixel for frozen_s: offline (the alarm side then counts the
    camera as not watching); online again with the first frame that differs."""
    from tests.capture.conftest import FAST

    walking, frozen = walking_frames(), {"on": False}
    still = walking(0)
    # a moving scene is never the same image: online for 2 s first
    _offline_while(router, make_site, lambda i: still if frozen["on"] else walking(i), {**FAST, "frozen_s": 1.5}, 2.0,
                   lambda on: frozen.update(on=on), "frozen: the same image for over 1.5 s")


def test_a_covered_camera_is_offline_until_it_sees_the_room_again(router, make_site):
    """A towel over the lens, a camera turned to a blank wall: frames arrive and differ (the sensor's
    noise), nothing is seen; a room whose every lens is covered must not count as watched.  Every
    frame with no image of a room for blind_s: offline, masks stop;
    online again with the first frame that shows the room.  A dim room (lights off, 10 % of the light)
    is still a room."""
    import numpy as np

    from tests.capture.conftest import FAST

    walking, mode, rng = walking_frames(), {"now": "dim"}, np.random.default_rng(0)

    def frame(i):
        img = walking(i)
        if mode["now"] == "covered":  # the light through a towel: one grey, and the sensor's noise
            return np.clip(60 + rng.normal(0, 6, img.shape), 0, 255).astype(np.uint8)
        return (img * 0.1).astype(np.uint8) if mode["now"] == "dim" else img

    # dim, but a room: online for 2.5 s (over blind_s) first
    _offline_while(router, make_site, frame, {**FAST, "blind_s": 1.5}, 2.5,
                   lambda on: mode.update(now="covered" if on else "lit"), "blind: no image of the room for over 1.5 s")


def test_a_camera_whose_light_never_stays_is_offline_until_a_background_is_learnt(router, make_site):
    """A flickering tube, a television in a dark room: every jump of the light re-learns the background
    and its masks are empty meanwhile (settling): frames arrive, nothing is seen.  Learning for over
    learn_max_s: offline, masks stop; online again once the light stays and a background is learnt."""
    import numpy as np

    from tests.capture.conftest import FAST

    walking, flicker = walking_frames(), {"on": False}

    def frame(i):
        img = walking(i)
        return (img * 0.35).astype(np.uint8) if flicker["on"] and (i // 3) % 2 else img

    _offline_while(router, make_site, frame, {**FAST, "learn_max_s": 3.5, "learn_steady_s": 1.0}, 2.5,
                   lambda on: flicker.update(on=on), "cannot learn the room: its background has been re-learnt for over 3.5 s")


def test_nobody_subscribing_means_background_only_and_nothing_published(router, make_site):
    cam = MjpegServer(walking_frames(), fps=20).start()
    site, _ = make_site(cam.url)
    svc = CaptureService(site, "living", "cam1", port=free_port())
    try:
        with ServerThread(svc):
            wait_until(lambda: svc.skipped > 20, timeout=15)
            published = svc.published
            time.sleep(0.5)
            assert svc.published <= published + 1 and svc.core.motion.background is not None
    finally:
        cam.stop()
