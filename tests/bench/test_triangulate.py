"""The blob-centroid triangulation baseline (bench/baselines/triangulate.py)."""
import numpy as np
import pytest

from bench_scenes import capture_only
from bench.baselines.common import score
from bench.baselines.triangulate import BlobTriangulator, for_room
from bench.bench_tracker import PEOPLE, masks, rig, room
from services.common.schema import MaskFrame


def test_two_people_are_found_where_they_stand_and_their_ghosts_are_not():
    cams = rig(4)
    frames = masks(PEOPLE[:2], cams)
    tri = for_room(cams, room(cams).bounds, z_model="centroid")
    dets = tri.detect(frames)
    assert len(dets) == 2, [d.position for d in dets]
    for x, y in PEOPLE[:2]:
        d = min(dets, key=lambda d: np.hypot(d.position[0] - x, d.position[1] - y))
        assert np.hypot(d.position[0] - x, d.position[1] - y) < 0.15
        assert 0.6 < d.position[2] < 1.1  # the middle of the 0-1.7 m cylinder
        assert len(d.cameras) == 4 and d.support == 1.0
        assert abs(d.top - 1.7) < 0.2


def test_tracks_start_after_min_hits_keep_their_id_and_end_when_the_person_is_gone():
    cams = rig(4)
    frames = masks(PEOPLE[:1], cams)
    empty = {c: MaskFrame(c, 0.0, 0, np.zeros_like(f.motion), f.cell_hist) for c, f in frames.items()}
    tri = for_room(cams, room(cams).bounds, min_hits=3, max_missing_s=0.5)
    out = [tri.step(i / 15, frames) for i in range(5)]
    assert [len(o) for o in out] == [0, 0, 1, 1, 1]
    assert {o[0]["id"] for o in out[2:]} == {1}
    assert set(out[-1][0]) >= {"id", "x", "y", "z", "vx", "vy", "vz", "fitness", "age_s", "cameras"}
    # torso model: the top of the cylinder (1.7 m) minus 0.5 m
    assert abs(out[-1][0]["z"] - 1.2) < 0.2
    assert tri.step(5 / 15, empty) != []  # unseen for a moment: the track coasts
    ended, end_t = [], None
    for i in range(6, 20):
        live = tri.step(i / 15, empty)
        ended += tri.lost
        if not live and end_t is None:
            end_t = i / 15
    assert [d["id"] for d in ended] == [1]
    assert 0.5 < end_t - 4 / 15 <= 0.5 + 1 / 15 + 1e-9  # max_missing_s after it was last seen


def test_a_short_simulated_walk_is_followed_within_centimetres():
    scene, frames = capture_only("walk", 10.0)
    tri = for_room(scene.cameras, scene.room.bounds)
    flat = for_room(scene.cameras, scene.room.bounds, z_model="centroid")
    steps, flat_steps = [], []
    for f in frames:
        steps.append((f.t, tri.step(f.t, f.masks), f.truth))
        flat_steps.append((f.t, flat.step(f.t, f.masks), f.truth))
    s = score(steps)
    assert s["median_error_m"] < 0.30 and s["tracked_fraction"]["anna"] >= 0.9, s
    assert s["identity_switches"]["anna"] == 0 and s["longest_false_track_s"] < 1.0, s
    # the triangulated centroids sit in the middle of the body, well under the torso
    assert score(flat_steps)["median_z_bias_m"] < -0.1


def test_bad_input_is_named():
    cams = rig(2)
    with pytest.raises(ValueError, match="at least two cameras"):
        BlobTriangulator({"c0": cams["c0"]}, (0, 0, 0), (5, 4, 2.6))
    with pytest.raises(ValueError, match="z_model"):
        for_room(cams, room(cams).bounds, z_model="head")
    tri = for_room(cams, room(cams).bounds)
    with pytest.raises(KeyError, match="unknown camera"):
        tri.step(0.0, {"x": None})
    bad = MaskFrame("c0", 0.0, 0, np.zeros((10, 12), bool), np.zeros((6, 8, 32), np.uint16))
    with pytest.raises(ValueError, match="c0: mask is 12x10"):
        tri.step(0.0, {"c0": bad})
