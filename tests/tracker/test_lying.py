"""People lying down (on the floor after a fall, on a bed): where their point is and how many
tracks they have.  The race's mean sits anywhere along a lying body (the middle of its hull,
or the legs of a second race born on it); the lying probe finds the body and its torso."""
import numpy as np
import pytest

from helpers.simrun import run_scenario
from services.common.config.body import BodyParams
from services.tracker.body import lying_body, published_z
from services.tracker.races import RaceInfo

BODY = BodyParams()


def _lying_frames(run, postures, after_s):
    return [(t, tracks, truth[0]) for t, tracks, truth in run.steps
            if t >= after_s and truth and truth[0]["posture"] in postures]


def test_someone_lying_on_the_floor_is_one_track_at_their_torso():
    """fall-forward, seed 1: a race on the legs used to survive each merge while a new one was
    born at the torso every 1.2 s (63 identity switches, p95 57 cm); seed 0's point sat 14 cm
    from the torso.  Anna is on the floor from about 7 s."""
    run = run_scenario("fall-forward", 16, seed=1)
    lying = _lying_frames(run, ("on_floor",), 8.0)
    assert len(lying) > 100
    one = [(tracks[0], truth) for t, tracks, truth in lying if len(tracks) == 1]
    assert len(one) >= 0.95 * len(lying), f"{len(lying) - len(one)} of {len(lying)} frames without exactly one track"
    xy = [np.hypot(tr["x"] - p["torso"][0], tr["y"] - p["torso"][1]) for tr, p in one]
    dz = [tr["z"] - p["torso"][2] for tr, p in one]
    assert np.median(xy) < 0.06 and np.percentile(xy, 95) < 0.12, np.round(np.percentile(xy, [50, 95]), 3)
    assert np.percentile(np.abs(dz), 95) < 0.08, np.round(np.percentile(dz, [5, 50, 95]), 3)
    assert run.summary["identity_switches"]["anna"] == 0, run.evaluator.score.switch_log


def test_someone_lying_on_a_bed_is_at_their_torso_above_the_floor_threshold():
    """lie-bed: on the mattress (0.5 m) her torso is at 0.6 m; the upright model put her point at
    half the hull's top, 0.42 m: under the fall rule's floor threshold (0.45 m), 14 cm off."""
    run = run_scenario("lie-bed", 14)
    lying = _lying_frames(run, ("lying",), 6.0)
    assert len(lying) > 80
    one = [(tracks[0], truth) for t, tracks, truth in lying if len(tracks) == 1]
    assert len(one) >= 0.95 * len(lying)
    err = [np.linalg.norm(np.subtract([tr["x"], tr["y"], tr["z"]], p["torso"])) for tr, p in one]
    assert np.median(err) < 0.06 and np.percentile(err, 95) < 0.12, np.round(np.percentile(err, [50, 95]), 3)
    assert min(tr["z"] for tr, _ in one) > 0.5


def _body_cells(angle_deg: float, head_cut_m: float = 0.0, step: float = 0.05):
    """Cells of a body lying along ``angle_deg``, torso centre at (2, 1): feet 1.05 m behind it,
    the top of the head 0.5 m ahead (less ``head_cut_m``); legs 0.2 m wide filling one level,
    chest and shoulders 0.35 m wide filling three, the head 0.2 m wide filling two."""
    a, b = np.meshgrid(np.arange(-1.05, 0.5 - head_cut_m + 1e-9, step), np.arange(-0.2, 0.2001, step))
    a, b = a.ravel(), b.ravel()
    half = np.where(a < -0.3, 0.1, np.where(a < 0.3, 0.175, 0.1))
    keep = np.abs(b) <= half + 1e-9
    a, b = a[keep], b[keep]
    w = np.where(a < -0.3, 1.0, np.where(a < 0.3, 3.0, 2.0))
    th = np.radians(angle_deg)
    axis, across = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
    return np.array([2.0, 1.0]) + a[:, None] * axis + b[:, None] * across, w


@pytest.mark.parametrize("angle", [0.0, 37.0, 90.0, 200.0])
def test_the_torso_of_a_lying_body_is_found_from_its_cells_whatever_its_direction(angle):
    xy, w = _body_cells(angle)
    torso, box, *_ = lying_body(xy, w, BODY, 0.92 * 1.6)
    assert np.linalg.norm(torso - [2.0, 1.0]) < 0.06, torso
    assert (box[:2] < xy.min(axis=0)).all() and (box[2:] > xy.max(axis=0)).all()


def test_a_missing_head_costs_half_of_what_is_missing_when_the_stature_is_known():
    """The face of someone on their back can match the floor's colour: the head's cells go.
    From the head end alone the torso would move the whole cut toward the feet."""
    xy, w = _body_cells(0.0, head_cut_m=0.3)
    torso, *_ = lying_body(xy, w, BODY, 0.92 * 1.68)
    assert abs(torso[0] - 2.0) < 0.3 / 2 + 0.03 and abs(torso[1] - 1.0) < 0.02, torso


def test_cells_that_are_not_a_long_body_are_no_lying_person():
    g = np.arange(-0.3, 0.3001, 0.05)
    gx, gy = np.meshgrid(g, g)
    crouching = np.column_stack([gx.ravel(), gy.ravel()]) + [2.0, 1.0]  # 0.65 m square
    assert lying_body(crouching, np.ones(len(crouching)), BODY, 1.5) is None
    g = np.arange(-0.6, 0.6001, 0.05)
    gx, gy = np.meshgrid(g, np.arange(-0.3, 0.3001, 0.05))
    wide = np.column_stack([gx.ravel(), gy.ravel()])  # 1.25 x 0.65 m: two people side by side, not a body
    assert lying_body(wide, np.ones(len(wide)), BODY, 1.5) is None


def test_where_the_person_stood_and_where_the_head_was_tell_the_head_end():
    """From two views (the others hidden by a sofa) the profile along the body is too coarse to
    tell the head: where the person stood before the fall is at their feet, and once found the
    head end stays where it was."""
    xy, _ = _body_cells(0.0)
    flat = np.ones(len(xy))  # no profile to go by: every cell fills one level
    feet, head = np.array([2.0 - 1.05, 1.0]), np.array([2.0 + 0.5, 1.0])
    for hint in ({"feet_near": feet}, {"head_near": head}, {"head_near": head + [0.15, 0.1], "feet_near": head}):
        torso, _, found, *_ = lying_body(xy, flat, BODY, 0.92 * 1.6, **hint)
        assert np.linalg.norm(found - head) < 0.1 and abs(torso[0] - 2.0) < 0.06, (hint, torso, found)
    for hint in ({"feet_near": head}, {"head_near": feet}):
        torso, _, found, *_ = lying_body(xy, flat, BODY, 0.92 * 1.6, **hint)
        assert np.linalg.norm(found - feet) < 0.1, (hint, found)
    # where they stood is no guide when it is about as far from both ends (someone who sat on a
    # bed and lay back) or far from the body (someone who tripped while walking): the profile
    # tells, and what only the profile told is not kept for the next frame
    bulk = np.where(xy[:, 0] > 1.7, 3.0, 1.0)
    for stood in ([1.75, 1.0], [2.0 + 0.5 + 1.5, 1.0]):
        torso, _, found, *_ = lying_body(xy, bulk, BODY, 0.92 * 1.6, feet_near=np.array(stood))
        assert found is None and abs(torso[0] - 2.0) < 0.06, (stood, torso, found)


def test_someone_on_the_floor_behind_a_sofa_is_tracked_at_their_torso():
    """fall-behind-sofa: the sofa hides the body from cam1 and cam2.  Before the probe left out
    pairs of views the race sat at her feet, 85 cm from her torso (tracked 19 % of the time)."""
    run = run_scenario("fall-behind-sofa", 16)
    lying = _lying_frames(run, ("on_floor",), 8.0)
    assert len(lying) > 100
    xy = [min(np.hypot(tr["x"] - p["torso"][0], tr["y"] - p["torso"][1]) for tr in tracks) for t, tracks, p in lying if tracks]
    assert len(xy) == len(lying)
    assert np.median(xy) < 0.08 and np.percentile(xy, 95) < 0.15, np.round(np.percentile(xy, [50, 95]), 3)


def test_the_profiles_guess_of_the_head_holds_until_it_disagrees_for_a_while():
    """With no better cue the profile guesses the head; a frame whose profile says the other end
    does not move the torso by half a body at once."""
    xy, _ = _body_cells(0.0)
    bulk = np.where(xy[:, 0] > 1.7, 3.0, 1.0)  # the profile says: head at the +x end
    feet = np.array([2.0 - 1.05, 1.0])
    torso, _, head, guess, disagrees = lying_body(xy, bulk, BODY, 1.5, guess_near=feet)
    assert head is None and disagrees and np.linalg.norm(guess - feet) < 0.1 and torso[0] < 1.8, (torso, guess)
    torso, _, _, guess, _ = lying_body(xy, bulk, BODY, 1.5, guess_near=feet, flip=True)
    assert np.linalg.norm(guess - feet) > 1.0 and abs(torso[0] - 2.0) < 0.06, (torso, guess)


def test_the_head_end_is_kept_when_the_cells_of_its_end_are_missed_for_a_frame():
    """From two views the cells of the head's end come and go: the head end is the end nearer
    where the head was (by half a metre, on the body's axis), and where it was is kept, and the
    body reaches it: the torso is where it was, not half of what is missing toward the feet (in
    day-in-the-flat's bed the head's end came and went, and the point with it, 28 cm); a point
    off the axis (the body moved) is no guide."""
    head = np.array([2.5, 1.0])
    xy, w = _body_cells(0.0, head_cut_m=0.6)
    flat = np.ones(len(xy))
    torso, box, found, *_ = lying_body(xy, flat, BODY, 0.92 * 1.6, head_near=head)
    assert np.array_equal(found, head) and abs(torso[0] - 2.0) < 0.05 and abs(torso[1] - 1.0) < 0.02, (torso, found)
    assert box[2] > head[0]  # the body's box (what capture keeps out of its background) holds the head
    _, _, found, *_ = lying_body(xy, flat, BODY, 0.92 * 1.6, head_near=head + [0.0, 0.6])
    assert found is None
    # cells short of the head by less than head_keep_m: the head stays too, it does not creep toward the feet
    xy, _ = _body_cells(0.0, head_cut_m=0.35)
    torso, _, found, *_ = lying_body(xy, np.ones(len(xy)), BODY, 0.92 * 1.6, head_near=head)
    assert np.array_equal(found, head) and abs(torso[0] - 2.0) < 0.05, (torso, found)


def test_the_profiles_guess_of_the_head_end_is_kept_as_a_known_one_when_its_cells_are_missed():
    """day-in-the-flat's evening bed: rose sat on the bed's edge and lay back, and only
    the profile told her head end.  Her cells reached her head on the
    pillow in one frame and ended 0.5 m short of it after: the profile's guess crept in with them
    and the torso went 28 cm toward her feet for the 100 s she lay there.  The guess is kept as a
    known head end is, and the body reaches it; a guess off the body's axis (it moved) is not."""
    head = np.array([2.5, 1.0])
    for cut in (0.35, 0.6):
        xy, _ = _body_cells(0.0, head_cut_m=cut)
        torso, box, found, guess, _ = lying_body(xy, np.ones(len(xy)), BODY, 0.92 * 1.6, guess_near=head)
        assert found is None and np.array_equal(guess, head) and abs(torso[0] - 2.0) < 0.05, (cut, torso, guess)
        assert box[2] > head[0]
    _, _, _, guess, _ = lying_body(xy, np.ones(len(xy)), BODY, 0.92 * 1.6, guess_near=head + [0.0, 0.6])
    assert not np.array_equal(guess, head + [0.0, 0.6]), guess


@pytest.fixture(scope="module")
def lie_sofa():
    """lie-sofa (seed 2), its first 22 s: bob lies down on the sofa at about 5 s."""
    return run_scenario("lie-sofa", 22.0, seed=2)


def test_a_body_on_a_sofa_that_the_probe_misses_for_a_moment_is_held(lie_sofa):
    """lie-sofa (seed 2): once the sofa's back hides bob from two cameras, the hull from the views
    left is sometimes too wide for a body (17.6 s, 21.1 s): he stopped lying for that frame and his
    point jumped 0.7 m to the race's mean on his legs.  A body missed for up to a second, the race
    still and low, is held where it was found."""
    run = lie_sofa
    lying = [(t, min(np.linalg.norm(np.subtract([tr["x"], tr["y"], tr["z"]], truth[0]["torso"])) for tr in tracks) if tracks else np.inf)
             for t, tracks, truth in run.steps if t >= 8.0]
    assert len(lying) > 200
    worst = max(lying, key=lambda x: x[1])
    assert worst[1] < 0.3, worst


def test_a_body_on_a_sofa_is_published_at_the_height_of_its_torso(lie_sofa):
    """From the two views the sofa's back leaves, the hull's top over bob is a wedge 0.34 m over
    his torso (0.25 m on the floor): under the top his point was 8 cm too high.  The middle of the
    body's hull in height (the lying probe's points inside it) is not."""
    dz = [min(tracks, key=lambda tr: np.hypot(tr["x"] - truth[0]["torso"][0], tr["y"] - truth[0]["torso"][1]))["z"] - truth[0]["torso"][2]
          for t, tracks, truth in lie_sofa.steps if t >= 8.0 and tracks and truth[0]["posture"] == "lying"]
    assert len(dz) > 200
    assert abs(np.median(dz)) < 0.04, np.median(dz)


def test_the_height_of_a_lying_person_is_the_lower_of_the_two_estimates():
    """Under the hull's top (too high over a sofa), or the middle of the body's hull (too high
    while the smoothed top still lags a fall, the probe's levels over the body): the lower.  A
    race under ``lying_top_m`` whose body the probe did not find (too short: the legs healed into
    the ghost where they stood) is someone lying too, not an upright person at half their top."""
    z = lambda **kw: published_z(BODY, RaceInfo(0, 0.0, **kw), 0.3)
    body = np.array([0.5, 1.5, 2.1, 1.9])
    assert z(top=0.89, body=body, body_z=0.56) == pytest.approx(0.56)  # on a sofa: the middle of the hull
    assert z(top=0.40, body=body, body_z=0.45) == pytest.approx(0.15)  # falling: under the top
    assert z(top=0.37) == pytest.approx(0.12)  # low, no body found
    assert z(top=0.30, body=body, body_z=0.02) == pytest.approx(BODY.min_z_m)
    assert z(top=1.70) > 1.0  # upright: the standing model


def test_a_tall_man_lying_on_a_high_sofa_is_one_track_at_his_torso():
    """lie-sofa-high (seed 0): a 1.86 m man on a 0.52 m sofa, the top of his hull at the lying probe's
    limit (0.93-1.07 m against 1.0).  Each frame over it made him someone sitting up, whose head end
    is where his upper body was (his legs: his point 0.9 m off), and the race that followed him there
    never found his body while one born on it did: two tracks on him for 42 s of his 40 s lying."""
    run = run_scenario("lie-sofa-high", 50.0, seed=0)  # and sits up, gets off the sofa (46-48 s)
    lying = _lying_frames(run, ("lying",), 7.0)
    assert len(lying) > 400
    one = [(tracks[0], truth) for t, tracks, truth in lying if len(tracks) == 1]
    assert len(one) >= 0.98 * len(lying), f"{len(lying) - len(one)} of {len(lying)} frames without exactly one track"
    err = [np.linalg.norm(np.subtract([tr["x"], tr["y"], tr["z"]], p["torso"])) for tr, p in one]
    assert np.median(err) < 0.1 and np.percentile(err, 95) < 0.2, np.round(np.percentile(err, [50, 95]), 3)
    # sitting up, his legs swing off the sofa 0.85 m from his race (over the cover radius): born on them,
    # a race was a second track for 1.1 s until he stood (with the lie-down's 0.13 s, 1.2 s in all)
    assert run.summary["duplicate_track_s"] <= 0.5, run.summary
    assert run.summary["identity_switches"]["ivan"] == 0, run.evaluator.score.switch_log


def test_someone_sitting_up_from_a_body_still_claims_its_box():
    """Someone sitting up from lying: the lying probe no longer finds their body, their race moves to their
    upper body and their legs stay where the body was; for hold_s the body's box, with the race's column,
    is where their person is (no birth explained by it, capture keeps it out of its background). Not a
    race whose top is not rising off the body (lying down onto a body another race found: births on it
    merge into it, as before)."""
    from services.replay.pipeline import RoomPipeline
    from services.replay.simsite import site_for_simulation
    from services.sim.world import Simulation

    sim = Simulation("lie-sofa-high", seed=0)
    site = site_for_simulation(sim)
    core = RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False).tracker
    p = core.p
    sat = core.races.found(np.array([[1.5, 3.6, 0.9]]), 0.0, core.rng, core.sigma)
    sat.top, sat.confirmed, sat.rising_t = 1.3, True, 10.0 + 0.4 * p.body.hold_s
    box = np.array([0.9, 3.0, 2.3, 4.2])
    sat.body_seen, sat.body_top = (10.0, np.array([1.8, 3.8]), 0.95, box), 0.95

    def extent(t):
        c = core._columns(t, np.array([0]))[0]
        return np.concatenate([c[:, :2].min(axis=0), c[:, :2].max(axis=0)])

    column = np.array([1.5 - p.claim_radius_m, 3.6 - p.claim_radius_m, 1.5 + p.claim_radius_m, 3.6 + p.claim_radius_m])
    both = np.concatenate([np.minimum(column[:2], box[:2]), np.maximum(column[2:], box[2:])])
    assert extent(10.0 + 0.5 * p.body.hold_s) == pytest.approx(both)
    assert extent(10.0 + 2.0 * p.body.hold_s) == pytest.approx(column)
    sat.rising_t = -np.inf  # its top not rising: a race sinking onto the body
    assert extent(10.0 + 0.5 * p.body.hold_s) == pytest.approx(column)
    sat.rising_t, sat.top = 10.0, 0.95 + 0.5 * p.body.hold_rise_m  # rising, but not off the body's level yet
    assert extent(10.0 + 0.5 * p.body.hold_s) == pytest.approx(column)
    sat.rising_t, sat.top = 10.0 + 0.4 * p.body.hold_s, 1.3
    sat.body = np.array([1.0, 3.1, 2.2, 4.1])  # lying now: its body's box alone, as before
    assert extent(10.0) == pytest.approx(sat.body)
    # his legs, off the sofa's front 0.8 m from his race: in every view inside the image box it claims
    sat.body = None
    claims = core._claims(10.0 + 0.5 * p.body.hold_s)[0]  # (C, 1, 4)
    legs = np.array([[1.15, 2.95, 0.25, 1.0]])
    uv = (core.rig.P @ legs.T)  # (C, 3, 1)
    uv = uv[:, :2, 0] / uv[:, 2:, 0]
    inside = ((uv >= claims[:, 0, :2]) & (uv <= claims[:, 0, 2:])).all(axis=1)
    assert inside.all(), inside
    later = core._claims(10.0 + 2.0 * p.body.hold_s)[0]
    assert not ((uv >= later[:, 0, :2]) & (uv <= later[:, 0, 2:])).all(axis=1).all()


def test_a_body_found_near_the_limit_is_probed_a_little_over_it_unless_its_top_rises():
    """The lying probe's limit for a race whose body it found in the last hold_s is its top while found
    (smoothed) plus hold_rise_m, at most lying_keep_m over lying_max_top_m; lying_max_top_m otherwise."""
    from services.replay.pipeline import RoomPipeline
    from services.replay.simsite import site_for_simulation
    from services.sim.world import Simulation

    sim = Simulation("lie-sofa-high", seed=0)
    site = site_for_simulation(sim)
    core = RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False).tracker
    body, p = core.body, core.p.body
    never, recent, old, low = (core.races.found(np.array([[1.0 + k, 2.0, 0.6]]), 0.0, core.rng, core.sigma) for k in range(4))
    recent.body_seen, recent.body_top = (9.5, np.array([2.0, 2.0]), 1.02, np.array([1.2, 1.8, 2.8, 2.2])), 0.98
    old.body_seen, old.body_top = (9.5 - 2 * p.hold_s, np.array([3.0, 2.0]), 1.02, np.array([2.2, 1.8, 3.8, 2.2])), 0.98
    low.body_seen, low.body_top = (9.5, np.array([4.0, 2.0]), 0.3, np.array([3.2, 1.8, 4.8, 2.2])), 0.3  # on the floor: getting up is not held
    limit = body._lying_limit(10.0)
    assert limit == pytest.approx([p.lying_max_top_m, min(0.98 + p.hold_rise_m, p.lying_max_top_m + p.lying_keep_m),
                                   p.lying_max_top_m, p.lying_max_top_m])


def _two_races_on_a_sofa(young_quality: float):
    from services.replay.pipeline import RoomPipeline
    from services.replay.simsite import site_for_simulation
    from services.sim.world import Simulation

    sim = Simulation("lie-sofa-high", seed=0)
    site = site_for_simulation(sim)
    core = RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False).tracker
    came = core.races.found(np.array([[1.9, 3.7, 0.7]]), 0.0, core.rng, core.sigma)  # followed him onto the sofa
    born = core.races.found(np.array([[1.2, 3.6, 0.7]]), 0.0, core.rng, core.sigma)  # born on his body, found it
    came.confirmed = born.confirmed = True
    came.quality, came.top, came.stature, came.stature_samples, came.walked = 0.5, 1.03, 1.6, 30, True
    born.quality, born.top = young_quality, 0.98
    born.body_seen, born.body_top = (0.0, np.array([1.8, 3.7]), 0.98, np.array([1.0, 3.4, 2.6, 4.0])), 0.98
    born.body = np.array([0.2, 3.3, 2.6, 4.1])
    return core, came, born


def test_a_race_on_a_lying_body_no_higher_than_it_merges_at_once_into_the_older():
    """A race inside the cells of a lying race's body whose top is neither rival_above_m over the body's
    nor merge_below_m under it is on that body: they merge at once, and the older race, which followed
    the person there, stays whatever its fitness, and goes on probing the body (over the lying probe's
    limit as the young one did)."""
    core, came, born = _two_races_on_a_sofa(young_quality=0.9)
    lost = core._merge(0.0)
    assert [tr.merged_into for tr in lost] == [came.id] and core.races.info == [came]
    assert came.body_seen is born.body_seen and came.body_top == born.body_top and came.stature == 1.6


@pytest.mark.parametrize("where, rise", [
    ("on the body", +0.30),  # sitting up on the sofa's edge, kneeling beside someone on the floor: higher
    ("on the body", -0.30),  # slumped on the floor against the sofa, their head among the body's cells: lower
    ("on the body", -0.50),
    ("in front of the sofa", 0.0),  # as high, within lying_merge_radius_m, but off the body's cells
])
def test_someone_beside_a_lying_body_does_not_merge_into_it(where, rise):
    """The same two races, the one that came over rival_above_m higher than the body, or more than
    merge_below_m lower (someone who fell in front of a sofa where someone lies: merged into the
    body on the sofa, over the floor threshold, their fall would raise no alarm), or off the body's
    cells: two people, no merge."""
    core, came, born = _two_races_on_a_sofa(young_quality=0.9)
    came.top = born.top + rise
    if where != "on the body":
        core.races.position[0, :2] = [1.9, 3.0]
    assert core._merge(0.0) == [] and core._merge(5.0) == []
    assert len(core.races.info) == 2
