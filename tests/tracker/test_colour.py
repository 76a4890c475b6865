"""Colour learning helpers of the tracker: which views a race re-learns its colour from."""
import numpy as np

from services.common.schema import MaskFrame
from services.tracker import colour


def test_the_views_where_races_overlap_are_found_per_camera():
    boxes = [
        [(0, 0, 10, 10), (5, 5, 15, 15), (50, 50, 60, 60)],  # camera 0: races 0 and 1 overlap
        [(0, 0, 10, 10), (10, 0, 20, 10), None],  # camera 1: touching edges do not overlap; race 2 not in view
    ]
    assert colour.overlapping(boxes).tolist() == [[True, True, False], [False, False, False]]
    assert colour.overlapping([[(0, 0, 10, 10)]]).tolist() == [[False]]


def test_a_race_histogram_sums_only_the_views_given():
    frames = [MaskFrame("a", 0.0, 1, np.zeros((4, 4), bool), np.zeros((1, 1, colour.HIST_LEN), np.uint16),
                        race_hist={7: np.full(colour.HIST_LEN, float(k + 1))}) for k in range(3)]
    assert colour.race_histogram(frames, 7)[0] == 6.0
    assert colour.race_histogram(frames, 7, np.array([True, False, True]))[0] == 4.0
