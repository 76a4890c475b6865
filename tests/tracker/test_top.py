"""The top of a person and so the published height: one camera of four lost, bending down, lying on a sofa, seated on a chair (a race on the lap, a stature from a sit-down, a seat)."""
import numpy as np
import pytest

from helpers.simrun import run_scenario


def test_someone_standing_still_while_a_camera_is_down_keeps_their_height():
    """camera-failure: cam2 is down from 8 to 16 s and anna stands still from about 11 s.  With
    three cameras her narrow neck falls under the probe's threshold in the combined fitness; the
    top must not end at her shoulders (it did: her point sank 16-23 cm below her torso)."""
    run = run_scenario("camera-failure", 15.5)
    dz = [tracks[0]["z"] - truth[0]["torso"][2] for t, tracks, truth in run.steps if 11.5 <= t <= 15.5 and len(tracks) == 1]
    assert len(dz) > 50
    assert np.percentile(np.abs(dz), 95) < 0.08, np.round(np.percentile(dz, [5, 50, 95]), 3)


def test_someone_bending_down_is_published_at_their_torso_not_under_it():
    """crouch-pickup: anna crouches (knees bent, 2.6-5.8 s), then bends from the hips (9.3-11.3 s).
    Bent over, the top of her hull is her back, 20 cm over her torso: the upright rule (a third
    of her stature under the top) put her point 27 cm under her torso.  Crouching and standing
    keep the upright rule."""
    run = run_scenario("crouch-pickup", 11.3)
    def dz(t0, t1):
        return [tracks[0]["z"] - truth[0]["torso"][2] for t, tracks, truth in run.steps if t0 <= t <= t1 and len(tracks) == 1]
    bend, crouch, stand = dz(9.6, 11.2), dz(3.0, 5.5), dz(7.0, 8.8)
    assert len(bend) > 20 and len(crouch) > 30 and len(stand) > 20
    assert np.percentile(np.abs(bend), 95) < 0.1, np.round(np.percentile(bend, [5, 50, 95]), 3)
    assert np.percentile(np.abs(crouch), 95) < 0.1, np.round(np.percentile(crouch, [5, 50, 95]), 3)
    assert np.percentile(np.abs(stand), 95) < 0.15, np.round(np.percentile(stand, [5, 50, 95]), 3)


def test_someone_lying_on_a_sofa_keeps_their_stature_and_their_head_end():
    """lie-sofa: bob (1.72 m) walks in and lies down on the sofa at about 5 s.  The race drifts
    along his body faster than a walk while its top is 0.9 m: that was taken for walking and his
    stature sank to 1.4 m as he sat down and to 1.1 m in 5 s lying (so the torso of his body, and his height when he gets up, came
    out wrong).  Only an upright walk (top over 1 m and near the stature learned so far, no body found) teaches it."""
    run = run_scenario("lie-sofa", 14.0)
    assert run.steps[-1][2][0]["posture"] == "lying"
    info = [r for r in run.pipeline.tracker.races.info if r.confirmed]
    assert len(info) == 1 and info[0].lying
    assert info[0].stature > 1.55, info[0].stature
    # his head end, once told, stays where it is (the profile of a body seen from two views
    # flipped it every few seconds: 65 cm off, his legs)
    xy = [np.hypot(tracks[0]["x"] - truth[0]["torso"][0], tracks[0]["y"] - truth[0]["torso"][1])
          for t, tracks, truth in run.steps if t >= 6.0 and len(tracks) == 1]
    assert len(xy) > 100 and max(xy) < 0.3, np.round(np.percentile(xy, [50, 95, 100]), 3)


def _luis(run, t0, t1):
    """(t, published z - torso z, x-y error) of the track nearest luis's torso, t0 <= t <= t1."""
    out = []
    for t, tracks, truth in run.steps:
        me = [p for p in truth if p["id"] == "luis"]
        if not (t0 <= t <= t1) or not me or not tracks:
            continue
        tor = np.array(me[0]["torso"])
        tr = min(tracks, key=lambda x: np.linalg.norm(np.array([x["x"], x["y"], x["z"]]) - tor))
        out.append((t, tr["z"] - tor[2], float(np.hypot(tr["x"] - tor[0], tr["y"] - tor[1]))))
    return np.array(out)


def test_a_race_on_a_seated_persons_lap_still_finds_their_top():
    """two-still-drift, seed 1: luis sits down on a chair as capture's bootstrap ends; the chair's
    back hides his back from two cameras, every camera sees his lap, and his race sat on it, 0.3-0.5 m
    in front of his torso: its column's top was his knees (0.9 m) and he was published at
    0.44-0.68 m for 14 s, a step from a fall (a suspected fall was raised there once).  The top of his
    hull round the race (his head, 1.45 m) is his top."""
    run = run_scenario("two-still-drift", 18.0, seed=1)
    d = _luis(run, 4.0, 18.0)
    assert len(d) > 150
    assert (d[:, 1] > -0.1).all(), np.round(np.percentile(d[:, 1], [0, 5, 50]), 3)


def test_a_sit_down_does_not_teach_a_stature():
    """two-still-drift, seed 2: luis (1.75 m) is first seen as he sits down; his race moved as fast as a
    walk while his top sank, and the stature it learned (1.1-1.4 m) put his point 19-26 cm over his
    torso.  A stature with samples taken while the top sank (a sit-down, not a walk), by a race that
    went nowhere, does not set a still person's torso."""
    run = run_scenario("two-still-drift", 20.0, seed=2)
    d = _luis(run, 5.0, 20.0)
    assert len(d) > 150
    assert np.median(np.abs(d[:, 1])) < 0.15, np.round(np.percentile(d[:, 1], [5, 50, 95]), 3)
    # not only most of the time: the stature a sit-down taught (1.45 m from 4 samples, none taken while the
    # top sank fast) must not hold him high for long either: a stature of a few frames gives way to the seat
    # found under him (p95 15.9 cm on 57a42c8, 5.2 with it; issue 24's bound for still people is 10)
    assert np.percentile(np.abs(d[:, 1]), 95) < 0.10, np.round(np.percentile(d[:, 1], [5, 50, 95]), 3)


def test_a_still_persons_torso_depth_comes_from_a_stature_only_when_it_was_a_walk():
    from services.common.config.body import BodyParams
    from services.tracker.body import published_z
    from services.tracker.races import RaceInfo
    p = BodyParams()
    n = p.stature_min_samples
    z = lambda walking=False, **kw: published_z(p, RaceInfo(0, 0.0, top=1.43, stature=1.2, **kw), 0.9, walking)
    assert z(sank=True, stature_samples=n) == pytest.approx(1.43 - p.head_to_torso_m)  # a sit-down's stature: the default depth
    for kw in ({}, {"travelled": True, "sank": True}):
        for samples in (n, 4):  # a short walk's stature is theirs (side-by-side: two walk a few steps and stand)
            assert z(stature_samples=samples, **kw) == pytest.approx(1.43 - p.torso_depth_fraction * 1.2)
    assert z(walking=True, sank=True) == pytest.approx(1.43 - p.torso_depth_fraction * 1.2)


def test_a_seated_persons_torso_is_placed_from_the_seat_when_their_stature_is_not_known():
    from services.common.config.body import BodyParams
    from services.tracker.body import published_z
    from services.tracker.races import RaceInfo
    p = BodyParams()
    z = lambda walking=False, top=1.43, **kw: published_z(p, RaceInfo(0, 0.0, top=top, **{"seat_top": top, **kw}), 0.9, walking)
    default, seated = 1.43 - p.head_to_torso_m, 0.45 + p.seated_torso_fraction * (1.43 - 0.45)
    assert seated < default
    assert z(seat=0.45, sitting=1.0) == pytest.approx(seated)
    assert z(seat=0.45, sitting=0.5) == pytest.approx(0.5 * (default + seated))  # taken to sit half way: half way
    assert z(seat=0.45) == z() == pytest.approx(default)  # not (yet) taken to sit
    assert z(seat=0.45, sitting=1.0, walking=True) == pytest.approx(default)
    n = p.stature_min_samples
    assert z(seat=0.45, sitting=1.0, stature=1.75, stature_samples=n) == pytest.approx(1.43 - p.torso_depth_fraction * 1.75)  # a walk's stature
    assert z(seat=0.45, sitting=1.0, stature=1.2, stature_samples=n, sank=True) == pytest.approx(seated)  # a sit-down's is not one
    # nor one of a few frames where they are found seated (a sit-down whose sinking no sample saw: luis, 1.75 m, 1.45 m
    # from 4): the seat rule places them from where that stature does, as far as they are taken to sit (someone who
    # got up and stands there, taken to sit less each frame, goes back to it)
    short = 1.43 - p.torso_depth_fraction * 1.45
    assert seated < short
    assert z(seat=0.45, sitting=1.0, stature=1.45, stature_samples=4) == pytest.approx(seated)
    assert z(seat=0.45, sitting=0.5, stature=1.45, stature_samples=4) == pytest.approx(0.5 * (short + seated))
    assert z(seat=0.45, sitting=1e-4, stature=1.45, stature_samples=4) == pytest.approx(short, abs=1e-3)
    assert z(seat=0.45, sitting=1.0, stature=1.45, stature_samples=n, travelled=True) == pytest.approx(1.43 - p.torso_depth_fraction * 1.45)
    assert z(top=1.05, seat=0.6, sitting=1.0) == z(top=1.05)  # never higher than the default depth puts it
    # getting up: the top rose over theirs while seated, half hold_rise_m (half way back), all of it (the default)
    assert z(seat=0.45, sitting=1.0, seat_top=1.43 - p.hold_rise_m / 2) == pytest.approx(0.5 * (default + seated))
    assert z(seat=0.45, sitting=1.0, seat_top=1.43 - p.hold_rise_m) == pytest.approx(default)


def test_someone_seated_whose_stature_was_never_seen_is_published_at_their_torso():
    """two-still-drift, seed 0: luis (1.75 m) sits down on a chair as capture's background is learnt,
    his walk never seen: his stature unknown, the default depth under his top (0.5 m, a 1.6 m
    adult's) put his point 11.5 cm over his torso for the whole scene.  The bottom of his hull under
    his chest is the seat: his torso is placed between the seat and the top.  rosa, standing
    beside, has none (her legs reach the floor)."""
    run = run_scenario("two-still-drift", 16.0, seed=0)
    d = _luis(run, 6.0, 16.0)
    assert len(d) > 100
    assert np.median(np.abs(d[:, 1])) < 0.05, np.round(np.percentile(d[:, 1], [5, 50, 95]), 3)
    infos = run.pipeline.tracker.races.info
    luis = min(infos, key=lambda r: np.linalg.norm(r.centre - [1.43, 1.23]) if r.centre is not None else 9)
    rosa = min(infos, key=lambda r: np.linalg.norm(r.centre - [4.4, 2.8]) if r.centre is not None else 9)
    assert (luis.stature is None or (luis.sank and not luis.travelled)) and luis.seat is not None and 0.3 < luis.seat < 0.55, (luis.stature, luis.seat)
    assert luis.sitting > 0.5, luis.sitting  # taken to sit (a frame whose top rose, a glitch of the head, takes some back)
    assert rosa.seat is None and rosa.sitting == 0.0, (rosa.seat, rosa.sitting)


def test_someone_seated_whose_stature_was_never_seen_stays_near_their_torso_and_gets_up_without_a_dip():
    """tests/tracker/scenes/sit-unseen-getup.yaml: max (1.82 m, broad) sits on a low armchair as the
    background is learnt, gets up at 18 s and stands.  Here the seat rule errs the other way (his hull's
    top is 8 cm under his head, its bottom 8 cm under the seat: 8 cm under his torso, the default depth
    1 cm); it must stay within 10 cm, and as he gets up his point must not stay low while his top
    rises (a first version dipped 15-30 cm for a frame or two there)."""
    from pathlib import Path
    run = run_scenario(str(Path(__file__).parent / "scenes" / "sit-unseen-getup.yaml"), 26.0)
    dz = lambda t0, t1: np.array([tracks[0]["z"] - truth[0]["torso"][2] for t, tracks, truth in run.steps if t0 <= t <= t1 and len(tracks) == 1])
    seated, up = dz(6.0, 17.5), dz(17.5, 26.0)
    assert len(seated) > 150 and len(up) > 100
    assert np.percentile(np.abs(seated), 95) < 0.1, np.round(np.percentile(seated, [5, 50, 95]), 3)
    assert up.min() > -0.15, np.round(np.percentile(up, [0, 5, 50]), 3)
    assert all(len(tracks) == 1 for t, tracks, truth in run.steps if t >= 3.0)


def test_someone_standing_whose_feet_the_masks_lost_is_not_seated():
    """fall-backward: anna stands from 2.5 s; her lower legs are not in the masks (the hull ends at
    0.35 m, like a seated person's at their chair).  Her legs' section there is no lap: no seat, and
    her point stays where the default depth puts it (taken for seated, it sank 33 cm under her torso)."""
    run = run_scenario("fall-backward", 5.8)
    dz = [tracks[0]["z"] - truth[0]["torso"][2] for t, tracks, truth in run.steps if 3.0 <= t <= 5.8 and len(tracks) == 1]
    assert len(dz) > 30
    assert np.median(dz) > -0.2, np.round(np.percentile(dz, [5, 50, 95]), 3)
    info = [r for r in run.pipeline.tracker.races.info if r.confirmed]
    assert len(info) == 1 and info[0].seat_t > 5.0 and info[0].sitting < 0.05, (info[0].seat_t, info[0].seat, info[0].sitting)


def test_the_centre_of_someone_seated_is_found_when_their_top_was_raised_off_them():
    """two-still-drift, seed 1: luis's race sits at his feet, and the highest column round it (the
    reach of the top) was on the room beside him (a bright wall in his white shirt's colours): the
    centre probe's grid round that column missed his torso, and his point was the race's, 42 cm off
    him, from 6 to 14 s.  Where the grid round a raised column finds no one, the grid round the race
    does."""
    run = run_scenario("two-still-drift", 14.0, seed=1)
    d = _luis(run, 6.0, 14.0)
    assert len(d) > 100
    assert np.percentile(d[:, 2], 95) < 0.1, np.round(np.percentile(d[:, 2], [50, 95, 100]), 3)


def test_getting_up_teaches_no_stature():
    """fall-getup started at 12 s, anna on the floor (the cameras never saw her stand): her race,
    born as she got up, moved as fast as a walk while her top rose through 1-1.4 m, and learned
    1.22 m for her 1.68 m; standing there her point was 15 cm over her torso.  A top rising faster
    than a walk's (walk_top_speed) takes no sample: until she walks, the default depth."""
    run = run_scenario("fall-getup", 33.0, seed=0, start_s=12.0, warmup_s=14.0)  # she walks off at 33.3 s
    dz = [tracks[0]["z"] - truth[0]["torso"][2] for t, tracks, truth in run.steps
          if t >= 30.5 and len(tracks) == 1 and truth[0]["posture"] == "standing"]
    assert len(dz) > 30
    assert np.median(dz) < 0.11, np.round(np.percentile(dz, [5, 50, 95]), 3)
