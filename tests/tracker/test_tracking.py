"""Tracker behaviour on short simulated scenes (4 cameras, 320x240): the real capture and
tracker cores, in process.  The long accuracy runs are benchmarks (bench/bench_tracker.py)."""
import dataclasses

import numpy as np
import pytest

from helpers.simrun import run_scenario
from services.replay.pipeline import RoomPipeline
from services.replay.simsite import site_for_simulation
from services.sim.world import Simulation


def test_a_walker_is_followed_within_centimetres():
    run = run_scenario("walk", 12)
    s = run.summary
    assert s["median_error_m"] < 0.10 and s["p95_error_m"] < 0.25, s
    assert s["tracked_fraction"]["anna"] >= 0.95
    assert s["identity_switches"]["anna"] == 0
    assert s["longest_false_track_s"] < 2.0


def test_two_people_crossing_keep_their_identities():
    # they cross at ~5 s and ~12 s; the first 4 s (capture learning its background, whose
    # start-up ghosts heal within ghost_s) are not scored
    run = run_scenario("cross-2", 22, warmup_s=4.0)
    s = run.summary
    assert s["identity_switches"] == {"anna": 0, "bob": 0}, s
    assert min(s["tracked_fraction"].values()) >= 0.9
    # 1.68 m and 1.80 m tall: the torso centre is found from each one's stature (the top while walking)
    assert abs(s["median_z_bias_m"]) < 0.03, s
    assert s["longest_false_track_s"] < 2.0


@pytest.fixture(scope="module")
def cross3():
    """cross-3's first 12 s: bob and anna cross at 2 s, carla enters at 3 s and walks through bob at 7 s."""
    return run_scenario("cross-3", 12)


def test_a_person_entering_is_tracked_within_one_second(cross3):
    run = cross3
    entered = next(e.t for e in run.sim.events() if e.kind == "entered" and e.person == "carla")
    first = next(t for t, tracks, truth in run.steps
                 if t >= entered and any(p["id"] == "carla" and p["in_room"] for p in truth)
                 and any(np.linalg.norm(np.subtract([tr["x"], tr["y"]], next(p["torso"][:2] for p in truth if p["id"] == "carla"))) < 0.5 for tr in tracks))
    assert first - entered <= 1.0


def test_three_people_meeting_keep_their_identities(cross3):
    """At 7 s carla walks right through bob (their torsos 5 cm apart): her race's colour must not
    be re-learned from the views where his person overlaps hers, or it takes his yellow shirt and
    follows him when they part (her race merged into his and she got a new one)."""
    s = cross3.summary
    assert s["identity_switches"] == {"anna": 0, "bob": 0, "carla": 0}, s
    assert min(s["tracked_fraction"].values()) >= 0.95, s


def test_a_track_ends_within_three_seconds_of_its_person_leaving():
    run = run_scenario("leave-room", 14)
    left = next(e.t for e in run.sim.events() if e.kind == "left")
    assert any(tracks for t, tracks, _ in run.steps if t < left)
    after = [t for t, tracks, _ in run.steps if t > left and tracks]
    assert not after or max(after) <= left + 3.0, f"tracks still alive {max(after) - left:.1f} s after the person left"


def test_losing_one_camera_of_four_keeps_the_track():
    run = run_scenario("camera-failure", 18)
    s = run.summary
    assert s["tracked_fraction"]["anna"] >= 0.97 and s["identity_switches"]["anna"] == 0, s
    during = [tracks for t, tracks, _ in run.steps if 9.0 <= t <= 15.0]
    assert all(len(tr) == 1 and "cam2" not in tr[0]["cameras"] for tr in during)


def test_a_track_without_evidence_is_not_published_where_its_person_no_longer_is():
    """lights-off-on: the lights go off at 10 s while anna walks.  Capture relearns its
    backgrounds (no camera votes for 2 s), then the dark shows nobody: her race has no evidence
    until it dies at ~13.8 s.  It used to be published all that time where she had been
    (up to 85 cm off); now only for ``unseen_publish_s`` (0.2 s) after its evidence ends."""
    run = run_scenario("lights-off-on", 14.5)
    off = 10.0
    err = [(t, np.linalg.norm(np.subtract([tr["x"], tr["y"], tr["z"]], truth[0]["torso"])))
           for t, tracks, truth in run.steps for tr in tracks]
    assert any(t < off for t, _ in err) and max(e for t, e in err if t < off) < 0.35
    # the lights take 0.2 s to go off; the masks stop showing her within a frame or two of that
    late = [(round(t, 2), round(e, 2)) for t, e in err if t >= off + 0.6]
    assert not late, f"tracks published where anna no longer is, after the lights went off: {late}"


def test_a_race_without_evidence_lives_on_unpublished_and_comes_back_with_its_id():
    """sam sits in the armchair; for 1.5 s every camera's masks say 'settling' (as after a
    lighting change: nothing to go on).  His track is not published after 0.2 s of that, his race
    is not killed (nobody dies while masks are unreliable), and once the masks come back the same
    track is published at him again."""
    sim = Simulation("sit-armchair-getup", seed=0)
    site = site_for_simulation(sim)
    pipe = RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False)
    gap = (8.0, 9.5)
    seen = []
    for i in range(int(11 * sim.fps)):
        t = sim.time(i)
        masks = {c: pipe.captures[c].process(sim.render(c, i).image, t, i + 1, pipe.models) for c in sim.camera_ids}
        if gap[0] <= t < gap[1]:
            masks = {c: dataclasses.replace(m, settling=True) for c, m in masks.items()}
        out = pipe.tracker.step(t, masks)
        pipe.models = out.models
        torso = sim.truth(i).to_dict()["people"][0]["torso"]
        seen.append((t, [(tr.id, np.linalg.norm(np.subtract([tr.x, tr.y, tr.z], torso))) for tr in out.tracks],
                     [r.id for r in pipe.tracker.races.info]))
    before = [tr for t, tr, _ in seen if 7.0 <= t < gap[0]]
    assert before and all(len(tr) == 1 for tr in before)
    sid = before[-1][0][0]
    hidden = [(t, tr, races) for t, tr, races in seen if gap[0] + 0.3 <= t < gap[1]]
    assert all(not tr and races == [sid] for _, tr, races in hidden), hidden
    after = [tr for t, tr, _ in seen if t >= gap[1] + 0.5]
    assert after and all(len(tr) == 1 and tr[0][0] == sid and tr[0][1] < 0.15 for tr in after), after


def test_no_phantom_track_in_an_empty_room_with_lighting_drift():
    run = run_scenario("empty-room-drift", 30)
    assert run.summary["longest_false_track_s"] <= 2.0


def test_the_point_of_a_lying_person_is_low_enough_for_the_fall_rule():
    run = run_scenario("fall-forward", 14)
    z = run.summary["track_z_by_posture"]
    assert z["on_floor"]["p95"] < 0.35, z  # the default floor threshold is 0.45 m
    assert z["standing"]["p5"] > 0.8


def test_a_still_person_stays_tracked_after_the_background_absorbed_them():
    """The paper's background model absorbs a sitting person at its next update; colour must
    then carry the track.  beta is shortened to 15 s so the update happens inside the scene."""
    run = run_scenario("sit-sofa-5min", 60, capture={"beta_s": 15.0})
    sitting = [(t, tracks) for t, tracks, truth in run.steps if truth and truth[0]["posture"] == "sitting"]
    assert sitting and sitting[-1][0] - sitting[0][0] > 30
    assert all(len(tr) == 1 for _, tr in sitting), "the sitting person must be tracked in every frame"
    ids = {tr[0]["id"] for _, tr in sitting}
    assert len(ids) == 1


def test_a_sitter_partly_hidden_in_one_view_is_published_at_their_middle():
    """On the sofa, the wardrobe hides the sitter's left side from cam1: the part of the centre
    probe's grid saturated in all four views is then a sliver at his right side (14 cm off); the
    view that cuts it is left out."""
    run = run_scenario("sit-sofa-5min", 20)
    err = [np.linalg.norm(np.subtract([tr[0]["x"], tr[0]["y"]], truth[0]["torso"][:2]))
           for t, tr, truth in run.steps if t > 8.0 and truth and truth[0]["posture"] == "sitting" and len(tr) == 1]
    assert len(err) > 100
    assert np.median(err) < 0.09, np.median(err)


def test_a_race_that_merges_into_another_is_reported_lost_with_the_one_it_merged_into():
    """A second race on a lying body merges into the first: the alarm service must learn that it
    is the same person (not a track lost near the floor), so the tracker says which one goes on.
    The limb check is off: it keeps fall-forward's extra races on her legs from being published
    at all (tests/tracker/test_limbs.py), and a race on a body where some view does not join it to
    the first is published and merges like these."""
    from services.replay.pipeline import RoomPipeline
    from services.replay.simsite import site_for_simulation
    from services.sim.world import Simulation

    sim = Simulation("fall-forward", seed=0)
    site = site_for_simulation(sim, tracker={"limb_reach_m": 0.0})
    pipe = RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False)
    lost = []
    for i in range(int(14 * sim.fps)):
        out = pipe.step(sim.time(i), {c: sim.render(c, i).image for c in sim.camera_ids}).tracker
        alive = {tr.id for tr in out.tracks}
        lost += [(tr.id, tr.merged_into, tr.merged_into in alive) for tr in out.lost]
    assert lost, "expected the extra races on the lying body to merge"
    assert all(into is not None and into_alive for _, into, into_alive in lost), lost


def test_capture_is_told_where_each_tracked_person_is_in_every_camera():
    """Every confirmed race goes to capture with its person box per camera, coloured or not yet,
    and the box holds the person (capture heals no start-up ghost there)."""
    from services.replay.pipeline import RoomPipeline
    from services.replay.simsite import site_for_simulation
    from services.sim.world import Simulation

    sim = Simulation("walk", seed=0)
    site = site_for_simulation(sim)
    pipe = RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False)
    checked = 0
    for i in range(int(5 * sim.fps)):
        out = pipe.step(sim.time(i), {c: sim.render(c, i).image for c in sim.camera_ids}).tracker
        models = {m.race: m for m in out.models}
        torso = np.array([sim.truth(i).to_dict()["people"][0]["torso"]])
        for tr in out.tracks:
            assert tr.id in models, f"no model for track {tr.id} at {out.t:.2f}"
            for cid, (x0, y0, x1, y1) in models[tr.id].person.items():
                u, v = sim.camera(cid).project(torso).uv[0]
                assert x0 <= u <= x1 and y0 <= v <= y1, (cid, (u, v), (x0, y0, x1, y1))
                checked += 1
    assert checked > 100


def test_two_people_side_by_side_are_two_tracks_again_soon_after_they_part():
    """Paper IV: people close together may share one race; once they part they must split."""
    run = run_scenario("side-by-side", 16)

    def gap(truth):
        a, b = (np.array(p["torso"][:2]) for p in truth)
        return float(np.linalg.norm(a - b))

    parted = next(t for t, _, truth in run.steps if t > 5.0 and gap(truth) > 0.8)  # 0.35 m apart until then
    for t, tracks, truth in run.steps:
        if t < parted + 1.5:
            continue
        for p in truth:
            d = [np.linalg.norm(np.subtract([tr["x"], tr["y"]], p["torso"][:2])) for tr in tracks]
            assert d and min(d) < 0.3, f"{p['id']} not tracked at {t:.1f} s ({parted:.1f} s: parted)"
        assert len(tracks) == 2, (t, tracks)


@pytest.mark.parametrize("outline", [2.0, 0.0])
def test_someone_who_stood_through_start_up_leaves_no_phantom_when_they_fall(outline):
    """fall-backward: she walks in and stands still while capture learns its background, so its
    median holds her.  When she falls, her ghost stays where she stood, and a race found on it
    protected it: a phantom stood there for the rest of the scene.  With outline ghosts (the
    default) her outline shows she came, so she shows from the start; with them off, the room
    the first sample had behind her is remembered and comes back once she has gone (until then
    she is followed on her legs, and as she falls the race on her ghost is lost for a moment).
    Either way: no phantom over 2 s, and she is one track."""
    run = run_scenario("fall-backward", 12.0, capture={"ghost_edge_ratio": outline})
    s = run.summary
    assert s["longest_phantom_s"] < 2.0, s
    assert all(len(tracks) == 1 for t, tracks, _ in run.steps if t >= 10.0)
    if outline:  # shown from the start: followed at her torso while she stands, not on her legs
        assert s["tracked_fraction"]["anna"] > 0.95, s
        standing = [min(np.linalg.norm(np.subtract([tr["x"], tr["y"], tr["z"]], truth[0]["torso"])) for tr in tracks)
                    for t, tracks, truth in run.steps if 3.0 <= t <= 5.5 and tracks]
        assert np.median(standing) < 0.15, np.median(standing)


def test_a_race_that_walked_tells_capture_so_and_one_that_did_not_does_not():
    """Colour models carry ``still`` for races that have not walked upright (born on a still blob,
    maybe a ghost): capture's outline ghosts may heal under those only."""
    run = run_scenario("walk", 4.0)
    models = run.pipeline.tracker.colour_models()
    assert models and not any(m.still for m in models)  # she walked in
    run = run_scenario("fall-backward", 5.0)  # she stood still through capture's start-up: her race never walked
    models = run.pipeline.tracker.colour_models()
    assert models and all(m.still for m in models)


def _two_races_on_one_person(z: float):
    """sit-still-drift's tracker with two confirmed races 0.1 m apart at (2.2, 3.9, ``z``): the tracker, the first, the second."""
    from services.replay.pipeline import RoomPipeline
    from services.replay.simsite import site_for_simulation
    from services.sim.world import Simulation

    sim = Simulation("sit-still-drift", seed=0)
    site = site_for_simulation(sim)
    core = RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False).tracker
    at = np.array([[2.2, 3.9, z]])
    stays = core.races.found(at, 0.0, core.rng, core.sigma)
    goes = core.races.found(at + [0.1, 0.0, 0.0], 0.0, core.rng, core.sigma)
    stays.confirmed = goes.confirmed = True  # only confirmed races are reported
    return core, stays, goes


def test_a_merge_keeps_the_stature_of_a_walk_over_that_of_a_sit_down():
    """Two races on one seated person merge: the one that stays was born as he sat down (its stature
    came as his top sank) and the one that goes walked in with him: his stature from the walk goes on."""
    core, stays, goes = _two_races_on_one_person(0.8)
    stays.quality, stays.stature, stays.stature_samples, stays.sank = 0.9, 1.3, 12, True
    goes.quality, goes.stature, goes.stature_samples, goes.walked, goes.travelled = 0.5, 1.84, 40, True, True
    assert core._merge(0.0) == []
    lost = core._merge(core.p.merge_after_s)
    assert [tr.merged_into for tr in lost] == [stays.id] and core.races.info == [stays]
    assert (stays.stature, stays.stature_samples, stays.sank, stays.travelled) == (1.84, 40, False, True)


def test_a_merge_keeps_the_published_race_over_a_fitter_unpublished_one():
    """A race held unpublished (a limb, joined to its person through the hull) merges into the
    published race of that person even when its fitness is better: the person's track id goes on."""
    core, stays, goes = _two_races_on_one_person(0.8)
    stays.quality, goes.quality, goes.confirmed = 0.5, 0.9, False
    core._merge(0.0)
    core._merge(core.p.merge_after_s)
    assert core.races.info == [stays]


@pytest.mark.parametrize("stays_walked", [True, False])
def test_a_merge_keeps_everywhere_either_race_walked(stays_walked):
    """Two races on one person merge: the one that stays was born late beside him (a short walk, or none)
    and the one that goes walked across the room with him.  Where the one that stays has been since its
    walk began (``walk_box``, by which the tracker judges capture's namings) takes in the other's walk: a
    race that walked in from elsewhere does not become, by a merge, one whose walk lies inside its box."""
    core, stays, goes = _two_races_on_one_person(1.2)
    stays.quality, goes.quality = 0.9, 0.5
    if stays_walked:
        stays.walked, stays.walk_from, stays.walk_box = True, np.array([2.1, 3.8]), np.array([2.1, 3.8, 2.25, 3.95])
    goes.walked, goes.travelled, goes.walk_from, goes.walk_box = True, True, np.array([0.5, 1.0]), np.array([0.5, 1.0, 2.3, 3.9])
    core._merge(0.0)
    core._merge(core.p.merge_after_s)
    assert core.races.info == [stays] and stays.walked and stays.travelled
    np.testing.assert_allclose(stays.walk_box, [0.5, 1.0, 2.3, 3.95] if stays_walked else [0.5, 1.0, 2.3, 3.9])
    assert stays.walk_from is not None
