"""The top of a person (and so the published height) with one camera of four lost."""
import numpy as np

from helpers.simrun import run_scenario


def test_someone_standing_still_while_a_camera_is_down_keeps_their_height():
    """camera-failure: cam2 is down from 8 to 16 s and anna stands still from about 11 s.  With
    three cameras her narrow neck falls under the probe's threshold in the combined fitness; the
    top must not end at her shoulders (it did: her point sank 16-23 cm below her torso)."""
    run = run_scenario("camera-failure", 15.5)
    dz = [tracks[0]["z"] - truth[0]["torso"][2] for t, tracks, truth in run.steps if 11.5 <= t <= 15.5 and len(tracks) == 1]
    assert len(dz) > 50
    assert np.percentile(np.abs(dz), 95) < 0.08, np.round(np.percentile(dz, [5, 50, 95]), 3)
