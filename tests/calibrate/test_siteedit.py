"""Writing a camera's calibration into a site file changes that entry only."""
import numpy as np
import pytest
import yaml

from services.calibrate import CalibrateError
from services.calibrate.markers import markers_from_dict
from services.calibrate.siteedit import set_camera_calibration

CAL = {"K": [[700.0, 0.0, 639.5], [0.0, 700.0, 479.5], [0.0, 0.0, 1.0]], "dist": [1.0e-05, 0.0, 0.0, 0.0, 0.0],
       "rvec": [0.1, 0.2, 0.3], "tvec": [1.0, 2.0, 3.0], "image_size": [1280, 960]}
SITE = """\
# my site
site: home   # the site
rooms:
  - id: living   # room
    bounds: {min: [0, 0, 0], max: [6, 4, 2.7]}
    cameras:
      - id: cam1
        source: rtsp://x   # cam one
        calibration:
          file: calibration/cam1.yaml   # old
      - id: cam2
        source: rtsp://y
        calibration: {file: c2.yaml}
      - id: cam3
        source: rtsp://z  # no calibration yet
      - {id: cam4, source: rtsp://w}
    zones: []  # after
rules: {}
"""


@pytest.mark.parametrize("camera", ["cam1", "cam2", "cam3", "cam4"])
def test_only_the_camera_entry_changes_and_the_comments_stay(camera):
    edit = set_camera_calibration(SITE, "s.yaml", "living", camera, CAL)
    assert edit.kept_layout and not edit.added_camera
    expected = yaml.safe_load(SITE)
    cam = next(c for c in expected["rooms"][0]["cameras"] if c["id"] == camera)
    cam["calibration"] = CAL
    assert yaml.safe_load(edit.new_text) == expected
    for comment in ("# my site", "# the site", "# room", "# cam one", "# no calibration yet", "# after"):
        assert comment in edit.new_text
    assert ("# old" in edit.new_text) == (camera != "cam1")  # the replaced value's own comment goes with it


def test_a_new_camera_is_appended_with_its_source():
    edit = set_camera_calibration(SITE, "s.yaml", "living", "cam5", CAL, source="rtsp://new")
    assert edit.kept_layout and edit.added_camera
    cams = yaml.safe_load(edit.new_text)["rooms"][0]["cameras"]
    assert cams[-1] == {"id": "cam5", "source": "rtsp://new", "calibration": CAL}
    assert edit.new_text.index("cam5") < edit.new_text.index("zones:")


def test_an_unusual_layout_falls_back_to_a_full_rewrite():
    text = "{site: home, rooms: [{id: living, bounds: {min: [0, 0, 0], max: [1, 1, 1]}, cameras: [{id: c, source: s}]}]}\n"
    edit = set_camera_calibration(text, "s.yaml", "living", "d", CAL, source="t")
    assert not edit.kept_layout
    assert yaml.safe_load(edit.new_text)["rooms"][0]["cameras"][1]["calibration"] == CAL


@pytest.mark.parametrize("text, room, camera, message", [
    (SITE, "kitchen", "cam1", "s.yaml: no room 'kitchen' (rooms: living)"),
    (SITE, "living", "cam9", "no camera 'cam9' in room 'living' (cameras: cam1, cam2, cam3, cam4)"),
    ("rooms: [\n", "living", "cam1", "s.yaml: YAML syntax error at line 2"),
    ("site: x\n", "living", "cam1", "not a site file"),
])
def test_what_cannot_be_edited_is_named(text, room, camera, message):
    with pytest.raises(CalibrateError) as exc:
        set_camera_calibration(text, "s.yaml", room, camera, CAL)
    assert message in str(exc.value) and exc.value.code == 2


def test_marker_corners_follow_the_printed_orientation():
    ms = markers_from_dict({"aruco": {"size": 0.2, "markers": [{"id": 0, "center": [1.0, 2.0, 0.0]},
                                                                 {"id": 1, "center": [3.0, 1.0, 0.0], "yaw": 90}]}}, "m")
    # OpenCV's corner order as printed: top-left, top-right, bottom-right, bottom-left; yaw 0: top towards +y
    assert np.allclose(ms.marker_corners(0), [[0.9, 2.1, 0], [1.1, 2.1, 0], [1.1, 1.9, 0], [0.9, 1.9, 0]])
    # turned 90 degrees counterclockwise seen from above: the top edge faces -x
    assert np.allclose(ms.marker_corners(1), [[2.9, 0.9, 0], [2.9, 1.1, 0], [3.1, 1.1, 0], [3.1, 0.9, 0]])
    measured = markers_from_dict({"aruco": {"size": 0.2, "markers": [{"id": 2, "corners": ms.marker_corners(1).tolist()}]}}, "m")
    R, t = measured.marker(2).frame()
    assert np.allclose(t, [3.0, 1.0, 0.0]) and np.allclose(R[:, 2], [0, 0, 1])
