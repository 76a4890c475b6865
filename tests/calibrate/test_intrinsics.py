"""Intrinsics from simulated views of a board held in front of a camera with a known, distorting lens."""
import cv2
import numpy as np
import pytest

from services.calibrate import CalibrateError, synth
from services.calibrate.boards import Board
from services.calibrate.frames import Frame
from services.calibrate.intrinsics import calibrate_intrinsics
from services.common.camera import Camera

# a 1280 x 960 camera with barrel distortion (a typical wide indoor lens)
TRUE = Camera(np.array([[690.0, 0.0, 652.0], [0.0, 688.0, 471.0], [0.0, 0.0, 1.0]]),
              np.array([-0.12, 0.05, 0.0006, -0.0004, 0.0]), np.zeros(3), np.zeros(3), 1280, 960)


def k_errors(K: np.ndarray) -> np.ndarray:
    """Relative error of fx, fy, cx, cy."""
    idx = ([0, 1, 0, 1], [0, 1, 2, 2])
    return np.abs(K[idx] - TRUE.K[idx]) / TRUE.K[idx]


def frames(images, prefix="view") -> list[Frame]:
    return [Frame(f"{prefix}{i:02d}", img) for i, img in enumerate(images)]


@pytest.fixture(scope="module")
def chessboard_views():
    return synth.board_views(TRUE, Board.parse("chessboard:9x6:0.025"), 12, seed=5)


def test_chessboard_views_give_K_within_one_percent_and_the_distortion(chessboard_views):
    res = calibrate_intrinsics(frames(chessboard_views), Board.parse("chessboard:9x6:0.025"))
    assert k_errors(res.camera.K).max() < 0.01, k_errors(res.camera.K)
    assert np.allclose(res.camera.dist[:2], TRUE.dist[:2], atol=0.01)
    assert res.rms_px < 0.3 and len(res.used) == 12
    # undistorting the image edge lands within a pixel of where the true lens puts it
    edge = np.array([[[5.0, 5.0]], [[1270.0, 950.0]], [[5.0, 480.0]]])
    assert np.abs(cv2.undistortPoints(edge, res.camera.K, res.camera.dist, P=TRUE.K)
                  - cv2.undistortPoints(edge, TRUE.K, TRUE.dist, P=TRUE.K)).max() < 1.0


def test_a_charuco_board_works_and_tolerates_views_cut_by_the_image_border():
    board = Board.parse("charuco:11x8:0.02:0.015")
    views = synth.board_views(TRUE, board, 8, seed=9, fill=(0.5, 0.9))
    # cut the board of one view by the image border: a chessboard would be lost, ChArUco keeps its corners
    views[0][:, 640:] = 150
    res = calibrate_intrinsics(frames(views), board)
    assert k_errors(res.camera.K).max() < 0.01, k_errors(res.camera.K)
    assert res.views[0].status == "used" and 6 <= res.views[0].corners < 70


def test_a_bent_board_view_is_rejected_and_the_rest_still_calibrate(chessboard_views):
    bent = chessboard_views[4]
    h, w = bent.shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    # the print was not flat: a 3-pixel wave across the board, no projective map explains it
    bent = cv2.remap(bent, xx + 3.0 * np.sin(yy / 25.0), yy + 2.0 * np.cos(xx / 31.0), cv2.INTER_LINEAR)
    images = list(chessboard_views)
    images[4] = bent
    board = Board.parse("chessboard:9x6:0.025")
    res = calibrate_intrinsics(frames(images), board)
    assert [v.status for v in res.views].count("rejected") == 1
    assert res.views[4].status == "rejected" and "px reprojection error" in res.views[4].reason
    assert k_errors(res.camera.K).max() < 0.01 and res.rms_px < 0.3
    # without rejection (a limit nothing exceeds) the bent view stays and spoils the fit
    kept = calibrate_intrinsics(frames(images), board, max_view_px=100.0)
    assert kept.rms_px > 2 * res.rms_px


def test_views_without_the_board_are_set_aside(chessboard_views):
    blank = np.full_like(chessboard_views[0], 120)
    res = calibrate_intrinsics(frames(chessboard_views[:6] + [blank]), Board.parse("chessboard:9x6:0.025"))
    assert res.views[-1].status == "no board" and len(res.used) == 6


def test_the_wrong_board_spec_finds_nothing_and_says_what_to_check(chessboard_views):
    # 10 x 7 squares counted instead of 9 x 6 inner corners
    with pytest.raises(CalibrateError, match=r"no chessboard:10x7:0.025 board found in any of the 2 view\(s\).*inner corners"):
        calibrate_intrinsics(frames(chessboard_views[:2]), Board.parse("chessboard:10x7:0.025"))


def test_too_few_views_and_mixed_sizes_are_refused(chessboard_views):
    board = Board.parse("chessboard:9x6:0.025")
    with pytest.raises(CalibrateError, match="found in only 3 of 3 view"):
        calibrate_intrinsics(frames(chessboard_views[:3]), board)
    small = cv2.resize(chessboard_views[1], (640, 480))
    with pytest.raises(CalibrateError, match="640x480 pixels, but view00 is 1280x960") as exc:
        calibrate_intrinsics(frames([chessboard_views[0], small]), board)
    assert exc.value.code == 2


@pytest.mark.parametrize("spec, message", [
    ("chessboard:9x6", "expected chessboard:COLSxROWS:SQUARE"),
    ("chessboard:9x6:25", "not between 1 mm and 1 m"),
    ("charuco:11x8:0.02:0.03", "marker side must be smaller"),
    ("charuco:11x8:0.02:0.015:DICT_4X4_30", "unknown ArUco dictionary"),
    ("charuco:20x20:0.02:0.015:DICT_4X4_50", "has 50 markers, the board needs 200"),
])
def test_bad_board_specs_are_explained(spec, message):
    with pytest.raises(CalibrateError, match=message) as exc:
        Board.parse(spec)
    assert exc.value.code == 2
