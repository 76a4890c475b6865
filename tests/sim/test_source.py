import time

import numpy as np
import pytest

from services.sim.source import SimCameraFailure, SimSource, parse_uri
from services.sim.world import Simulation


def test_a_uri_opens_one_camera_of_a_library_scenario():
    src = SimSource("sim://walk?realtime=0#cam3")
    assert (src.width, src.height, src.fps, src.colour) == (320, 240, 15.0, True)
    assert src.camera.width == 320 and src.frame_count == 450
    first = src.read()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8 and src.t == 0.0
    src.read()
    assert src.t == pytest.approx(1 / 15)
    assert np.array_equal(first, Simulation("walk").render("cam3", 0).image)
    src.close()


def test_query_options_are_parsed():
    assert parse_uri("sim://fall-forward?realtime=0&loop=1&seed=7#cam2") == (
        "fall-forward", "cam2", {"realtime": False, "loop": True, "seed": 7, "start": 0.0})
    assert parse_uri("sim:///tmp/x.yaml#c")[0] == "/tmp/x.yaml"
    assert parse_uri("sim://walk")[1] is None


@pytest.mark.parametrize("uri, message", [
    ("rtsp://walk#cam1", "not a sim:// URI"),
    ("sim://#cam1", "no scenario"),
    ("sim://walk?speed=2#cam1", "unknown query key 'speed'"),
    ("sim://walk?realtime=maybe#cam1", "realtime='maybe': expected 0 or 1"),
    ("sim://walk?seed=x#cam1", "seed='x': expected a number"),
    ("sim://walk#cam9", "no camera 'cam9' in scenario 'walk' (cameras: cam1, cam2, cam3, cam4)"),
    ("sim://walk", "say which camera after '#'"),
    ("sim://no-such-scenario#cam1", "scenario file not found"),
])
def test_bad_uris_say_what_is_wrong(uri, message):
    with pytest.raises(ValueError) as info:
        SimSource(uri)
    assert message in str(info.value) and (uri in str(info.value) or uri.startswith("rtsp"))


def test_the_end_of_the_scenario_returns_none_unless_looping():
    src = SimSource("sim://walk?realtime=0&start=29.8#cam1")
    frames = [src.read() for _ in range(3)]
    assert frames[0] is not None and src.read() is None
    looping = SimSource("sim://walk?realtime=0&loop=1&start=29.9#cam1")
    looping.read(), looping.read()
    assert looping.read() is not None and looping.t == 0.0


def test_a_failure_window_raises_and_reading_on_continues():
    src = SimSource("sim://camera-failure?realtime=0&start=7.95#cam2")
    assert src.read() is not None
    with pytest.raises(SimCameraFailure) as info:
        src.read()
    assert isinstance(info.value, OSError) and "cam2" in str(info.value)
    failures = 1
    while True:
        try:
            frame = src.read()
            break
        except SimCameraFailure:
            failures += 1
    assert frame is not None and src.t == pytest.approx(16.0) and failures == 8 * 15


def test_a_reopened_failed_camera_resumes_where_it_failed():
    uri = "sim://camera-failure?realtime=0&start=7.95#cam2"
    src = SimSource(uri)
    src.read()
    for _ in range(10):
        with pytest.raises(SimCameraFailure):
            src.read()
    src.close()
    again = SimSource(uri)
    with pytest.raises(SimCameraFailure):
        again.read()
    assert again.t == pytest.approx((119 + 11) / 15)


def test_realtime_paces_frames_at_fps():
    src = SimSource("sim://walk?realtime=1#cam1")
    src.read()  # the first frame also sets up the camera
    start = time.monotonic()
    for _ in range(6):
        src.read()
    elapsed = time.monotonic() - start
    assert 5 / 15 - 0.02 <= elapsed < 6 / 15 + 0.5  # the first may come at once if the warm-up frame was late
