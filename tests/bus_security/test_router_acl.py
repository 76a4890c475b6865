"""The box's router, started with the configuration ``eldercare deploy bus-secrets`` generates, enforces it.

Every forgery below is followed by a legitimate message from the same session; once that one has
arrived, the forged one would have too (one session, one router, in order). The control test runs
the same forgeries through the same router without its access-control block, where they arrive:
so "nothing arrived" means "refused", not "too slow".
"""
from __future__ import annotations

import time

import pytest
import zenoh

from services.common.bus import zenoh_config

from helpers.procs import eldercare, free_port, stop

from .secured import SITE, Heard, Secured, wait_for

P = f"eldercare/{SITE}"
ALARM = f"{P}/living/alarms/fall-forged"
MY_MASKS = f"{P}/living/cam/cam1/masks"
MY_STATE = f"{P}/living/cam/cam1/state"
OTHER_CAMERA = f"{P}/living/cam/cam2/masks"
OTHER_ROOM_CAMERA = f"{P}/bedroom/cam/cam1/masks"
TRACKS = f"{P}/living/tracks"
OTHER_ROOM_TRACKS = f"{P}/bedroom/tracks"
FORGED = (ALARM, OTHER_CAMERA, OTHER_ROOM_CAMERA, TRACKS, OTHER_ROOM_TRACKS)


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    b = Secured(tmp_path_factory.mktemp("box"))
    yield b
    b.stop()


def forgeries(box: Secured) -> dict[str, Heard]:
    """capture.living.cam1 forges, then publishes its own masks and state; what legitimate listeners
    (each with its own credentials and its service's own subscriptions) heard."""
    with box.session("alarm") as alarm, box.session("tracker.living") as living, box.session("tracker.bedroom") as bedroom, \
            box.session("capture.living.cam1") as capture:
        heard = {"alarms": Heard(alarm, f"{P}/*/alarms/*"), "tracks": Heard(alarm, f"{P}/*/tracks"),
                 "states": Heard(alarm, f"{P}/*/cam/*/state"), "living masks": Heard(living, f"{P}/living/cam/*/masks"),
                 "bedroom masks": Heard(bedroom, f"{P}/bedroom/cam/*/masks")}
        time.sleep(0.5)  # the observers' subscriptions have reached the capture's session
        for n in range(3):
            for key in FORGED:
                capture.put(key, f"forged {n}".encode())
        capture.put(MY_STATE, b"online")
        capture.put(MY_MASKS, b"masks 1")
        assert wait_for(lambda: heard["living masks"].has(MY_MASKS, b"masks 1")), "the capture's own masks did not arrive"
        assert wait_for(lambda: heard["states"].has(MY_STATE, b"online")), "the capture's own camera state did not arrive"
        time.sleep(0.3)
    return heard


def test_without_credentials_a_session_cannot_connect(box):
    with pytest.raises(zenoh.ZError):
        box.session(None, wait=False)


def test_a_wrong_password_is_refused(box, tmp_path):
    wrong = tmp_path / "wrong"
    wrong.write_text("not-the-password-of-capture-living-cam1-at-all\n")
    with pytest.raises(zenoh.ZError):
        box.session("capture.living.cam1", wrong, wait=False)
    # another service's valid password does not open this user either
    with pytest.raises(zenoh.ZError):
        box.session("alarm", box.password_file("notify"), wait=False)
    box.session("capture.living.cam1", wait=False).close()  # the right one does


def test_a_user_without_a_password_is_a_clear_error(box, tmp_path, monkeypatch):
    monkeypatch.setenv("ELDERCARE_SECRETS_DIR", str(tmp_path))  # no bus_password there
    monkeypatch.delenv("ELDERCARE_BUS_PASSWORD", raising=False)
    monkeypatch.delenv("ELDERCARE_BUS_PASSWORD_FILE", raising=False)
    with pytest.raises(zenoh.ZError, match="bus user alarm has no password"):
        zenoh_config(box.bus_config(None).model_copy(update={"user": "alarm"}))


def test_the_environment_gives_the_user_and_the_password(box, monkeypatch):
    """What a container gets: ELDERCARE_BUS_USER and the password as the secret bus_password."""
    monkeypatch.setenv("ELDERCARE_BUS_USER", "tracker.living")
    monkeypatch.setenv("ELDERCARE_BUS_PASSWORD_FILE", str(box.password_file("tracker.living")))
    with box.session(None, wait=False) as tracker, box.session("alarm") as alarm:
        heard = Heard(alarm, f"{P}/*/tracks")
        assert wait_for(lambda: (tracker.put(TRACKS, b"t"), heard.has(TRACKS))[1]), "tracker.living's tracks did not arrive"


def test_a_capture_cannot_forge_alarms_other_cameras_or_tracks(box):
    heard = forgeries(box)
    assert not heard["alarms"].keys(), "a capture's forged alarm reached the alarm's subscriber"
    assert not heard["tracks"].keys(), "a capture's forged tracks arrived"
    assert not heard["living masks"].has(OTHER_CAMERA), "a capture published another camera's masks"
    assert not heard["bedroom masks"].keys(), "a capture published another room's masks"


def test_control_without_access_control_the_same_forgeries_arrive(tmp_path):
    """The test above can fail: through the same router without its access_control block, they arrive."""
    open_box = Secured(tmp_path, acl=False)
    try:
        heard = forgeries(open_box)
    finally:
        open_box.stop()
    assert heard["alarms"].has(ALARM) and heard["tracks"].has(OTHER_ROOM_TRACKS)
    assert heard["living masks"].has(OTHER_CAMERA) and heard["bedroom masks"].has(OTHER_ROOM_CAMERA)


def test_only_the_alarm_service_puts_alarms_and_notify_hears_them(box):
    with box.session("notify") as notify, box.session("tracker.living") as tracker, box.session("alarm") as alarm:
        heard = Heard(notify, f"{P}/*/alarms/*")
        time.sleep(0.5)
        for _ in range(3):
            tracker.put(ALARM, b"forged by a tracker")
        real = f"{P}/living/alarms/fall-1"
        assert wait_for(lambda: (alarm.put(real, b"confirmed"), heard.has(real))[1]), "the alarm service's alarm did not reach notify"
        time.sleep(0.3)
        assert heard.keys() and set(heard.keys()) == {real}


def test_a_capture_cannot_eavesdrop_on_alarms_or_tracks(box):
    with box.session("capture.living.cam1") as capture, box.session("alarm") as alarm, box.session("tracker.living") as tracker:
        spy_alarms, spy_tracks = Heard(capture, f"{P}/*/alarms/*"), Heard(capture, f"{P}/**")
        own = Heard(capture, f"{P}/living/colour")  # what a capture does read
        time.sleep(0.5)
        alarm.put(f"{P}/living/alarms/fall-2", b"confirmed")
        tracker.put(TRACKS, b"tracks")
        assert wait_for(lambda: (tracker.put(f"{P}/living/colour", b"models"), own.has(f"{P}/living/colour"))[1])
        time.sleep(0.3)
        assert not spy_alarms.keys() and all(k == f"{P}/living/colour" for k in spy_tracks.keys())


def test_a_capture_cannot_hold_another_services_liveliness_token(box):
    """notify counts the alarm service as running while its token is there: a capture cannot fake it."""
    with box.session("notify") as notify, box.session("capture.living.cam1") as capture:
        fake = capture.liveliness().declare_token(f"{P}/alive/alarm/main")
        own = capture.liveliness().declare_token(f"{P}/alive/capture/living.cam1")
        heard = Heard(notify, f"{P}/alive/*/*", liveliness=True)
        assert wait_for(lambda: heard.has(f"{P}/alive/capture/living.cam1")), "the capture's own token was not seen"
        time.sleep(0.3)
        assert not heard.has(f"{P}/alive/alarm/main")
        fake.undeclare()
        own.undeclare()


def test_a_late_watcher_sees_the_tokens_declared_before_it(box):
    """history=True (notify, mqtt, dashboard) is a liveliness query: allowed to the watchers."""
    with box.session("alarm") as alarm, box.session("notify") as notify:
        token = alarm.liveliness().declare_token(f"{P}/alive/alarm/main")
        time.sleep(0.5)
        heard = Heard(notify, f"{P}/alive/*/*", liveliness=True)
        assert wait_for(lambda: heard.has(f"{P}/alive/alarm/main")), "notify did not see the alarm service's token"
        token.undeclare()


def test_a_capture_sees_that_its_masks_are_wanted(box):
    """capture publishes masks only while someone subscribes (matching status): the ACL lets it know."""
    with box.session("capture.living.cam1") as capture:
        pub = capture.declare_publisher(MY_MASKS)
        time.sleep(0.3)
        assert not pub.matching_status.matching
        with box.session("tracker.living") as tracker:
            tracker.declare_subscriber(f"{P}/living/cam/*/masks", lambda s: None)
            assert wait_for(lambda: pub.matching_status.matching), "the capture never learns that the tracker listens"


def test_a_real_service_runs_with_its_generated_credentials(box):
    """``eldercare tracker`` as a container runs it: ELDERCARE_BUS_USER and the secret bus_password."""
    env = {"ELDERCARE_BUS_USER": "tracker.living", "ELDERCARE_BUS_PASSWORD_FILE": str(box.password_file("tracker.living"))}
    with box.session("operator") as operator:
        status = Heard(operator, f"{P}/status/**")
        alive = Heard(operator, f"{P}/alive/*/*", liveliness=True)
        proc = eldercare("tracker", "--site", str(box.site), "--room", "living", "--port", str(free_port()), env=env)
        try:
            assert wait_for(lambda: status.has(f"{P}/status/tracker/living"), timeout=30), "no status from the tracker"
            assert wait_for(lambda: alive.has(f"{P}/alive/tracker/living"))
        finally:
            stop(proc)
