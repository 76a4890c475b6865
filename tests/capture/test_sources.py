"""services/capture/sources.py and core input checks: files once and looping, bad URIs, bad frames."""
import cv2
import numpy as np
import pytest

from capture.scenes import Person, Room
from services.capture.core import CaptureCore, FrameError
from services.capture.sources import SourceError, open_source, redact
from services.common.config.capture import CaptureParams
from services.common.schema import ColourModel


@pytest.fixture
def video(tmp_path):
    path = tmp_path / "clip.avi"
    room = Room(640, 480)
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (640, 480))
    for i in range(10):
        out.write(room.render([Person(x=40 + 5 * i, y=215)])[0])
    out.release()
    return path


def test_a_file_plays_once_then_ends_or_loops_with_growing_media_time(video):
    with open_source(str(video), realtime=False) as src:
        frames = [src.read() for _ in range(11)]
    assert all(f.shape == (480, 640, 3) for f in frames[:10]) and frames[10] is None
    with open_source(f"file://{video}", realtime=False, loop=True) as src:
        times = []
        for _ in range(25):
            assert src.read() is not None
            times.append(src.media_time)
    assert all(b > a for a, b in zip(times, times[1:]))


def test_relative_paths_are_read_from_the_site_directory(video):
    with open_source(video.name, base_dir=video.parent, realtime=False) as src:
        assert src.read() is not None


@pytest.mark.parametrize("uri, problem", [
    ("gopher://cam", "unknown source scheme 'gopher'"),
    ("/no/such/clip.mp4", "no such file"),
    ("v4l2:///dev/video97", "no such video device"),
    ("", "empty source URI"),
    ("sim://no-such-scenario#cam1", "sim://no-such-scenario#cam1"),
])
def test_bad_uris_raise_a_source_error_naming_the_uri_and_the_problem(uri, problem):
    with pytest.raises(SourceError, match=problem.replace("(", r"\(")):
        open_source(uri)


def test_a_corrupt_video_file_is_reported(tmp_path):
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"\x00\x00\x00\x18ftypmp42 this is not a video" * 50)
    with pytest.raises(SourceError, match="broken.mp4"):
        src = open_source(str(bad), realtime=False)
        src.read()


def test_passwords_never_appear_in_names():
    assert redact("rtsp://admin:s3cret@10.0.0.5:554/stream") == "rtsp://admin:***@10.0.0.5:554/stream"
    assert redact("http://10.0.0.5/video.cgi") == "http://10.0.0.5/video.cgi"


@pytest.mark.parametrize("frame, problem", [
    (np.zeros((240, 320, 3), np.float32), "expected a uint8 image"),
    (np.zeros((240, 320, 2), np.uint8), "got shape"),
    (np.zeros((1, 320, 3), np.uint8), "got shape"),
    ("not an image", "expected a uint8 image"),
])
def test_bad_frames_raise_a_frame_error_naming_the_camera(frame, problem):
    core = CaptureCore(CaptureParams(), "hall-cam")
    with pytest.raises(FrameError, match=f"camera hall-cam: .*{problem}"):
        core.process(frame, 0.0, 0)


def test_frames_of_any_size_are_processed_at_the_processing_resolution():
    core = CaptureCore(CaptureParams(), "cam1", (320, 240))
    mf = core.process(Room(640, 480).render([])[0], 0.0, 0)
    assert mf.shape == (240, 320) and not core.aspect_mismatch
    core.process(np.zeros((720, 1280, 3), np.uint8), 0.1, 1)
    assert core.aspect_mismatch  # 16:9 into 4:3: the calibration would not fit; /status says so


def test_colour_models_that_break_the_limits_are_not_applied_and_say_why():
    core = CaptureCore(CaptureParams(max_races=1), "cam1")
    img = Room().render([Person(x=100, y=215)])[0]
    models = [ColourModel(1, [(100, 130, 60, 255, 40, 255)], {"cam1": (80, 90, 120, 220)}),
              ColourModel(2, [(100, 130, 60, 255, 40, 255)], {"cam1": (0, 0, 50, 50)}),  # over max_races
              ColourModel(3, [(100, 101, 0, 255, 0, 255)], {"cam1": (0, 0, 50, 50)}),  # a narrow probe
              ColourModel(4, [(100, 130, 60, 255, 40, 255)], {"cam2": (0, 0, 50, 50)})]  # no ROI here
    mf = core.process(img, 0.0, 0, models)
    assert sorted(mf.colour) == [1]
    assert "max_races" in core.rejected_models[2] and "narrower" in core.rejected_models[3]
    assert "no ROI" in core.rejected_models[4]
    x0, y0, x1, y1 = core.roi(models[0])
    outside = np.ones((240, 320), bool)
    outside[y0:y1, x0:x1] = False
    assert mf.colour[1].any() and not (mf.colour[1] & outside).any()
    # the re-learning histogram counts the ROI's person pixels (moving or of the race's colour)
    person = (mf.motion | mf.colour[1])[y0:y1, x0:x1]
    assert 0 < mf.race_hist[1][:16].sum() == person.sum() < (x1 - x0) * (y1 - y0)


def test_a_tracked_person_standing_still_at_start_up_is_not_healed_away_as_a_ghost():
    """Someone who walks in as the background is learned and then stands still looks, to the
    camera alone, like a start-up ghost, unless their outline tells (outline ghosts, on by
    default).  The tracker says where its people are (a model with no colour yet, only the
    person's box): there capture heals nothing, and applies no colour."""
    room = Room()
    person_px = room.render([Person(x=80, y=215)])[1] > 0
    ys, xs = np.nonzero(person_px)
    told = [ColourModel(7, [], {}, {"cam1": (int(xs.min()) - 5, int(ys.min()) - 5, int(xs.max()) + 6, int(ys.max()) + 6)})]
    at = lambda i: [Person(x=80 - 4 * (28 - i), y=215)] if i < 28 else [Person(x=80, y=215)]  # noqa: E731
    no_outline = CaptureParams(ghost_edge_ratio=0.0)
    alone, outline, tracked = CaptureCore(no_outline, "cam1"), CaptureCore(CaptureParams(), "cam1"), CaptureCore(no_outline, "cam1")
    for i in range(int(6 * 15)):
        img = room.render(at(i))[0]
        a = alone.process(img, i / 15, i)
        o = outline.process(img, i / 15, i)
        b = tracked.process(img, i / 15, i, told if i >= 30 else None)
    assert (a.motion & person_px).mean() / person_px.mean() < 0.1  # healed away: the camera alone cannot tell
    assert (o.motion & person_px).mean() / person_px.mean() > 0.8  # ... unless by their outline
    assert (b.motion & person_px).mean() / person_px.mean() > 0.8
    assert b.colour == {} and tracked.rejected_models == {}
