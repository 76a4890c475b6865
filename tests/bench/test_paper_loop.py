"""The per-individual loop baseline of the 2009 tracker (bench/baselines/paper_loop.py)."""
import numpy as np
import pytest

from bench_scenes import ROOT  # noqa: F401  (puts the checkout on sys.path for bench.*)
from bench.baselines.common import Scene
from bench.baselines.paper_loop import PaperLoopTracker, speed
from bench.bench_tracker import PEOPLE, masks, rig, room
from services.common.config import TrackerParams
from services.tracker.fitness import CameraRig, FitnessModel


@pytest.fixture(scope="module")
def synthetic():
    cams = rig(4)
    return cams, masks(PEOPLE[:2], cams)


def test_its_motion_fitness_is_the_vectorised_one_where_every_camera_sees_the_point(synthetic):
    cams, frames = synthetic
    loop = PaperLoopTracker(room(cams), cams, TrackerParams(seed=0))
    loop.step(0.0, {c: None for c in cams})  # no masks yet: nothing to vote
    assert loop.iteration == 0 and loop.races == []
    loop.step(0.1, frames)
    ours = FitnessModel(CameraRig(cams))
    ours.set_masks([frames[c].motion for c in cams], {})
    rng = np.random.default_rng(3)
    pts = np.concatenate([rng.uniform([0, 0, 0], [5, 4, 2.6], (300, 3)),
                          np.array([1.0, 1.0, 0.0]) + rng.uniform([-0.25, -0.25, 0.1], [0.25, 0.25, 1.6], (100, 3))])
    s = ours.evaluate(pts)
    want = ours.explorer_fitness(s, slice(None))
    got = np.array([loop.evaluate(*p)[0] for p in pts])
    all_see = s.seen.all(axis=0)
    assert all_see.sum() > 150
    np.testing.assert_allclose(got[all_see], want[all_see], atol=1e-9)
    assert (got[300:][all_see[300:]] >= 0.8).mean() > 0.5  # inside the person: fit
    # a point seen by fewer cameras is less fit than the average over those that see it (the paper's sum)
    part = s.seen.any(axis=0) & ~all_see
    assert np.all(got[part] <= want[part] + 1e-9)


def test_it_founds_one_race_per_person_and_follows_them(synthetic):
    cams, frames = synthetic
    loop = PaperLoopTracker(room(cams), cams, TrackerParams(seed=1))
    t = 0.0
    for _ in range(40):
        t += 1 / 15
        out = loop.step(t, frames)
    assert len(out.tracks) == 2, [(tr.id, tr.x, tr.y) for tr in out.tracks]
    for x, y in PEOPLE[:2]:
        d = min(np.hypot(tr.x - x, tr.y - y) for tr in out.tracks)
        assert d < 0.15
    # the paper's point is the fitness-weighted mean of the individuals: inside the 0-1.7 m cylinder
    assert all(0.3 < tr.z < 1.6 for tr in out.tracks)


def test_speed_is_measured_on_the_masks_of_bench_tracker():
    r = speed(1, cameras=2, iterations=3, settle_steps=20)
    assert r["races"] == 1 and r["iterations_per_s"] > 0
    with pytest.raises(ValueError, match="people must be"):
        speed(0)


def test_bad_input_is_named():
    cams = rig(2)
    loop = PaperLoopTracker(room(cams), cams)
    frames = masks(PEOPLE[:1], cams)
    with pytest.raises(KeyError, match="unknown camera"):
        loop.step(0.0, {"nope": None})
    small = {c: f for c, f in frames.items()}
    small["c0"] = type(frames["c0"])("c0", 0.0, 0, np.zeros((10, 10), bool), frames["c0"].cell_hist)
    with pytest.raises(ValueError, match="c0: mask is 10x10"):
        loop.step(0.0, small)


def test_it_finds_the_walker_of_a_simulated_scene_within_a_second_of_the_first_masks():
    scene = Scene("walk", tracker="paper_loop")
    found = None
    for f in scene.frames(4.0):
        anna = f.truth[0]["torso"]
        if f.t < 2.0:  # capture learns its background: no masks, no races
            assert f.tracker.tracks == []
        near = [tr for tr in f.tracker.tracks if np.hypot(tr.x - anna[0], tr.y - anna[1]) < 0.3]
        if near and found is None:
            found = f.t
    assert found is not None and found <= 3.0, found
    assert len(f.tracker.tracks) == 1
    assert f.tracker.models, "the race learned its colour (III-D)"
