"""The calibrate commands on bad input: a message that names what is wrong and where, an exit
code (2: bad input, 1: data that does not calibrate), nothing deleted, never a traceback."""
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from services.calibrate.boards import Board
from services.calibrate.markers import detect_markers
from services.cli import main
from services.common.camera import Camera

from .scene import BOARD, MARKERS_DOC, markers_doc, true_camera

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def work(installed, tmp_path):
    """A copy of the installed site, cam1's intrinsics and kept floor picture, the markers file."""
    for name in ("site.yaml", "cam1.yaml", "cam1-floor.png", "markers.yaml"):
        shutil.copy(installed.folder / name, tmp_path / name)
    return tmp_path


def extrinsics(work, *extra, image="cam1-floor.png", markers="markers.yaml", camera="cam1"):
    return main(["calibrate", "extrinsics", str(work / "site.yaml"), str(work / image), "--room", "living", "--camera", camera,
                 "--intrinsics", str(work / "cam1.yaml"), "--markers", str(work / markers), *extra])


def test_no_board_in_any_view_exits_1_and_keeps_the_images(tmp_path, capsys):
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"v{i}.png"), np.full((480, 640), 100 + i, np.uint8))
    code = main(["calibrate", "intrinsics", "--board", BOARD, "--out", str(tmp_path / "cam.yaml"), str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith("eldercare calibrate intrinsics: no chessboard:9x6:0.025 board found in any of the 3 view(s)")
    assert "Traceback" not in err and not (tmp_path / "cam.yaml").exists()
    assert len(list(tmp_path.glob("v*.png"))) == 3


def test_a_video_calibrates_and_is_deleted_afterwards(installed, sim, tmp_path, capsys):
    video = tmp_path / "board.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (1280, 960), isColor=False)
    for f in sorted((installed.folder / "cam1-board").glob("*.png")):  # kept by --keep-images
        for _ in range(3):  # the board held still for a moment
            w.write(cv2.imread(str(f), cv2.IMREAD_GRAYSCALE))
    w.release()
    code = main(["calibrate", "intrinsics", "--board", BOARD, "--out", str(tmp_path / "cam.yaml"), "--max-views", "15", str(video)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "board.avi@0" in out and "from 15 of 15 view(s)" in out
    K, true = Camera.load(tmp_path / "cam.yaml").K, true_camera(sim, "cam1").K
    assert np.abs(np.diag(K)[:2] / np.diag(true)[:2] - 1).max() < 0.01
    assert not video.exists() and "deleted 1 calibration file(s)" in out


@pytest.mark.parametrize("text, message", [
    ("aruco: {size: 0.2, markers: [{id: 0, center: [1, 1, 0]}\n", "YAML syntax error at line 2"),
    ("aruco: {size: 0.2, markers: [{id: 0, centre: [1, 1, 0]}]}\n", "aruco.markers[0].centre: unknown key"),
    ("aruco: {size: 0.2, markers: [{id: 0, center: [1, 1, 0]}, {id: 60, center: [2, 1, 0]}]}\n",
     "aruco.markers[1].id: 60 is not in DICT_4X4_50 (ids 0-49)"),
    ("aruco: {size: 0.2, dictionary: DICT_9X9_1, markers: [{id: 0, center: [1, 1, 0]}]}\n", "unknown ArUco dictionary 'DICT_9X9_1'"),
    ("aruco: {size: 0.2, markers: [{id: 0, center: [1, 1, 0]}, {id: 0, center: [2, 1, 0]}]}\n", "ids must be unique (repeated: 0)"),
    ("points: [{id: p, at: [1, 1, 0], pixels: {cam1: [5000, 10]}}]\n", "point p: pixel (5000, 10) for cam1 is outside the 1280x960 image"),
    ("- just a list\n", "expected a mapping with aruco and/or points"),
])
def test_a_bad_markers_file_is_named_with_what_is_wrong(work, capsys, text, message):
    (work / "bad.yaml").write_text(text)
    before = (work / "site.yaml").read_text()
    code = extrinsics(work, markers="bad.yaml")
    err = capsys.readouterr().err
    assert code == 2 and message in err and str(work / "bad.yaml") in err, err
    assert (work / "site.yaml").read_text() == before and (work / "cam1-floor.png").exists()


def test_unknown_room_camera_and_files_exit_2(work, capsys):
    cases = [
        (["--dry-run"], {"camera": "cam9"}, "no camera 'cam9' in room 'living' (cameras: cam1, cam2, cam3, cam4); add it"),
        (["--dry-run"], {"image": "nothere.png"}, "nothere.png: no such file"),
        (["--dry-run"], {"markers": "nothere.yaml"}, "nothere.yaml: markers file not found"),
    ]
    for extra, kw, message in cases:
        assert extrinsics(work, *extra, **kw) == 2
        assert message in capsys.readouterr().err
    (work / "cam1.yaml").write_text("not: a calibration\n")
    assert extrinsics(work) == 2
    assert "missing field 'camera_matrix'" in capsys.readouterr().err
    code = main(["calibrate", "extrinsics", str(work / "site.yaml"), str(work / "cam1-floor.png"), "--room", "kitchen",
                 "--camera", "cam1", "--intrinsics", str(work / "cam1.yaml"), "--markers", str(work / "markers.yaml")])
    assert code == 2 and "no room 'kitchen' (rooms: living)" in capsys.readouterr().err


def test_a_picture_without_the_markers_exits_1(work, capsys):
    cv2.imwrite(str(work / "empty.png"), np.full((960, 1280), 90, np.uint8))
    assert extrinsics(work, image="empty.png") == 1
    err = capsys.readouterr().err
    assert "camera cam1 sees 0 of the markers and points" in err and (work / "empty.png").exists()


def test_markers_of_another_dictionary_are_not_seen(work, capsys):
    doc = markers_doc()
    doc["aruco"]["dictionary"] = "DICT_5X5_50"
    (work / "other.yaml").write_text(yaml.safe_dump(doc))
    assert extrinsics(work, markers="other.yaml") == 1
    assert "printed from the dictionary the file names" in capsys.readouterr().err


def test_a_new_camera_is_added_with_source_and_a_dry_run_writes_nothing(work, capsys):
    before = (work / "site.yaml").read_text()
    assert extrinsics(work, "--dry-run", "--source", "rtsp://10.0.0.9/stream", camera="cam5") == 0
    out = capsys.readouterr().out
    assert "+      - id: cam5" in out and "+        source: rtsp://10.0.0.9/stream" in out and "dry run" in out
    assert (work / "site.yaml").read_text() == before and (work / "cam1-floor.png").exists()
    assert not (work / "site.yaml.bak").exists()


def test_errors_reach_the_shell_without_a_traceback(work):
    (work / "bad.yaml").write_text("aruco: [\n")
    proc = subprocess.run([sys.executable, "-m", "services.cli", "calibrate", "extrinsics", str(work / "site.yaml"),
                           str(work / "cam1-floor.png"), "--room", "living", "--camera", "cam1", "--intrinsics",
                           str(work / "cam1.yaml"), "--markers", str(work / "bad.yaml")], cwd=ROOT, capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"eldercare calibrate extrinsics: {work / 'bad.yaml'}: YAML syntax error")


def test_report_needs_a_room_when_the_site_has_several(work, capsys):
    doc = yaml.safe_load((work / "site.yaml").read_text())
    second = dict(doc["rooms"][0], id="kitchen")
    doc["rooms"].append(second)
    (work / "two.yaml").write_text(yaml.safe_dump(doc))
    assert main(["calibrate", "report", str(work / "two.yaml"), "--out", str(work / "r")]) == 2
    assert "choose one with --room (living, kitchen)" in capsys.readouterr().err
    assert main(["calibrate", "report", str(work / "two.yaml"), "--room", "attic", "--out", str(work / "r")]) == 2
    assert "no room 'attic'" in capsys.readouterr().err


def test_printed_board_and_marker_pages_are_detectable(tmp_path, capsys):
    assert main(["calibrate", "board", "--board", BOARD, "--out", str(tmp_path / "board.png"), "--dpi", "150"]) == 0
    img = cv2.imread(str(tmp_path / "board.png"), cv2.IMREAD_GRAYSCALE)
    px = 0.025 * 150 / 0.0254
    assert img.shape[1] == pytest.approx(12 * px, rel=0.01)  # 10 squares and a square of margin each side
    assert Board.parse(BOARD).detect(img) is not None
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(MARKERS_DOC))
    assert main(["calibrate", "markers", str(tmp_path / "m.yaml"), "--out", str(tmp_path / "pages"), "--dpi", "100"]) == 0
    pages = sorted((tmp_path / "pages").glob("marker-*.png"))
    assert len(pages) == len(MARKERS_DOC["aruco"]["markers"])
    page = cv2.imread(str(tmp_path / "pages" / "marker-7.png"), cv2.IMREAD_GRAYSCALE)
    assert page.shape == (round(0.297 * 100 / 0.0254), round(0.210 * 100 / 0.0254))
    found, _ = detect_markers(page, "DICT_4X4_50")
    assert list(found) == [7]
    side = np.linalg.norm(found[7][1] - found[7][0])
    assert side == pytest.approx(0.2 * 100 / 0.0254, rel=0.03)
