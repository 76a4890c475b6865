"""services/common/colour.py: histograms, learning boxes from them (paper III-D), applying boxes."""
import cv2
import numpy as np
import pytest

from services.common.colour import (MIN_BOX_SPAN, apply_boxes, boxes_from_hist, cell_histograms, check_boxes,
                                    display_colour, hsv_hist, to_hsv)
from services.common.schema import HIST_LEN


def patch(bgr, size=(20, 20)) -> np.ndarray:
    img = np.zeros((*size, 3), np.uint8)
    img[:] = bgr
    return img


def test_histogram_holds_the_three_marginals_of_every_pixel():
    hsv = to_hsv(patch((200, 60, 40)))
    hist = hsv_hist(hsv.reshape(-1, 3))
    assert hist.shape == (HIST_LEN,)
    assert hist[:16].sum() == hist[16:24].sum() == hist[24:].sum() == 400


def test_cell_histograms_count_only_motion_pixels_in_their_cell():
    hsv = to_hsv(patch((200, 60, 40), (240, 320)))
    motion = np.zeros((240, 320), bool)
    motion[0:10, 0:10] = True  # 100 pixels in cell (row 0, col 0)
    motion[235:240, 310:320] = True  # 50 pixels in the last cell
    hist = cell_histograms(hsv, motion, grid=(8, 6))
    assert hist.shape == (6, 8, HIST_LEN) and hist.dtype == np.uint16
    per_cell = hist[:, :, :16].sum(axis=2)
    assert per_cell[0, 0] == 100 and per_cell[5, 7] == 50 and per_cell.sum() == 150


@pytest.mark.parametrize("bgr, name", [
    ((200, 60, 40), "blue shirt"),
    ((40, 40, 200), "red shirt (hue wraps around 0)"),
    ((30, 160, 40), "green shirt"),
    ((230, 230, 230), "white shirt (achromatic)"),
    ((25, 25, 25), "black trousers (achromatic)"),
])
def test_boxes_learned_from_a_colour_cover_that_colour_and_not_others(bgr, name):
    noisy = np.clip(patch(bgr, (40, 40)).astype(int) + np.random.default_rng(1).normal(0, 4, (40, 40, 3)), 0, 255).astype(np.uint8)
    hsv = to_hsv(noisy)
    boxes = boxes_from_hist(hsv_hist(hsv.reshape(-1, 3)))
    assert boxes and check_boxes(boxes) is None, name
    assert apply_boxes(hsv, boxes).mean() > 0.95, name
    others = [c for c in [(200, 60, 40), (40, 40, 200), (30, 160, 40), (230, 230, 230), (25, 25, 25)] if c != bgr]
    for other in others:
        assert apply_boxes(to_hsv(patch(other)), boxes).mean() == 0.0, f"{name} also matches {other}"


def test_only_bins_over_the_fraction_define_the_colour():
    # 60 % blue, 40 % red stripes: both over 35 % -> two hue boxes; 80/20 -> only the blue one
    for share, expect_red in ((0.6, True), (0.8, False)):
        img = patch((200, 60, 40), (50, 50))
        img[int(50 * share):] = (40, 40, 200)
        boxes = boxes_from_hist(hsv_hist(to_hsv(img).reshape(-1, 3)))
        red = apply_boxes(to_hsv(patch((40, 40, 200))), boxes).all()
        assert red == expect_red


def test_empty_histogram_gives_no_model_and_a_wrong_length_is_an_error():
    assert boxes_from_hist(np.zeros(HIST_LEN)) == []
    with pytest.raises(ValueError, match="32 counts"):
        boxes_from_hist(np.ones(10))


@pytest.mark.parametrize("boxes, problem", [
    ([], "no boxes"),
    ([(0, 179, 0, 255, 0, 255)] * 5, "at most"),
    ([(100, 102, 0, 255, 0, 255)], "narrower"),
    ([(100, 120, 0, 255, 50, 60)], "narrower"),
    ([(100, 200, 0, 255, 0, 255)], "outside"),
    ([(100, 120, 90, 80, 0, 255)], "outside"),
])
def test_boxes_that_could_probe_the_image_are_refused(boxes, problem):
    assert problem in check_boxes(boxes)
    assert MIN_BOX_SPAN[0] > 3


def test_wrapped_hue_box_matches_both_ends_of_the_circle():
    hsv = np.array([[[175, 200, 200], [3, 200, 200], [90, 200, 200]]], np.uint8)
    assert apply_boxes(hsv, [(170, 5, 100, 255, 100, 255)]).tolist() == [[True, True, False]]


def test_display_colour_is_the_centre_of_the_first_box():
    blue = display_colour(boxes_from_hist(hsv_hist(to_hsv(patch((200, 60, 40))).reshape(-1, 3))))
    r, g, b = (int(blue[i:i + 2], 16) for i in (1, 3, 5))
    assert b > r and b > g
    assert display_colour([]) == "#808080"
    assert cv2.cvtColor  # the helpers are plain OpenCV underneath
