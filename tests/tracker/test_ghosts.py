"""A race that stood on a ghost dies with it (TrackerCore._ghost_deaths): capture reports the blobs
it healed as ghosts; a race that has not walked, with no motion left where it stands, in min_views
cameras, is no one."""
import dataclasses

import numpy as np
import pytest

from helpers.simrun import run_scenario
from services.common.schema import HIST_LEN, MaskFrame
from services.replay.pipeline import RoomPipeline
from services.replay.simsite import site_for_simulation
from services.sim.world import Simulation


def _tracker():
    sim = Simulation("walk", seed=0)
    site = site_for_simulation(sim)
    return RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False).tracker


def _frames(tracker, point, ghost_in, moving_in=(), moving_at=None):
    """Masks of every camera: motion only round the points ``moving_at`` (default ``[point]``) in
    the cameras ``moving_in``, and a healed ghost box round ``point`` in the cameras ``ghost_in``."""
    out = {}
    for c, cid in enumerate(tracker.rig.ids):
        w, h = (int(v) for v in tracker.rig.size[c])
        u, v = np.rint(tracker.rig.project_image(c, np.asarray([point]))[0]).astype(int)
        motion = np.zeros((h, w), bool)
        if c in moving_in:
            for mu, mv in np.rint(tracker.rig.project_image(c, np.asarray([point] if moving_at is None else moving_at))).astype(int):
                motion[max(0, mv - 12):mv + 12, max(0, mu - 6):mu + 6] = True
        ghosts = [(max(0, u - 15), max(0, v - 30), min(w, u + 15), min(h, v + 30))] if c in ghost_in else []
        out[cid] = MaskFrame(cid, 0.0, 1, motion, np.zeros((6, 8, HIST_LEN), np.uint16), ghosts=ghosts)
    return out


@pytest.mark.parametrize("case", ["on a ghost", "walked on the spot", "travelled", "still before", "moving", "someone beside",
                                  "someone beside, followed", "someone beside, followed unpublished", "one view", "lighting change"])
def test_a_race_that_has_not_walked_anywhere_dies_with_the_ghost_healed_under_it(case):
    """A race stands on a blob (motion at its position in every view); then capture heals it as a
    ghost and reports its box.  Dies: on the ghost, however fast it moved at birth (walked, not
    travelled).  Lives: a race that walked somewhere; one that had no motion there before (a
    still person carried by colour); one with motion left where it is; one with an individual on
    someone beside it (a person getting up next to the ghost of where they lay), also when the race
    following that person is not yet published; one whose ghost healed in a single view (no 3D
    evidence); and any while a lighting change makes the masks unreliable.  Dies: the race with an
    individual on someone beside it whom another published race follows (it is needed by no one)."""
    tracker = _tracker()
    point, beside = np.array([2.0, 2.0, 0.8]), np.array([2.0, 2.45, 0.8])
    seeds = np.array([point] * 3 + [beside] * 2) if case.startswith("someone beside") else np.tile(point, (5, 1))
    info = tracker.races.found(seeds, 0.0, tracker.rng, tracker.sigma)
    info.confirmed = True
    info.walked = case in ("walked on the spot", "travelled")
    info.travelled = case == "travelled"
    followed = case.startswith("someone beside, followed")
    if followed:  # the person beside has a race of their own, which stays (motion where it is)
        published = case == "someone beside, followed"  # the other born just now is not confirmed by 1.1 s
        other = tracker.races.found(np.tile(beside, (5, 1)), 0.0 if published else 1.0, tracker.rng, tracker.sigma)
        other.confirmed = published
    cams = range(len(tracker.rig.ids))
    before = tracker.step(1.0, _frames(tracker, point, [], moving_in=() if case == "still before" else cams,
                                       moving_at=[point, beside] if case.startswith("someone beside") else None))
    assert not before.lost
    ghost_in = [0] if case == "one view" else list(cams)
    moving_in = cams if case == "moving" or case.startswith("someone beside") else ()
    frames = _frames(tracker, point, ghost_in, moving_in, [beside] if case.startswith("someone beside") else None)
    if case == "lighting change":
        frames = {c: dataclasses.replace(f, lighting_change=(c == tracker.rig.ids[0])) for c, f in frames.items()}
    out = tracker.step(1.1, frames)
    alive = info.id in [r.id for r in tracker.races.info]
    if case in ("on a ghost", "walked on the spot", "someone beside, followed"):
        assert not alive and [tr.id for tr in out.lost] == [info.id]  # reported lost, like any death
    else:
        assert alive and not out.lost
    if followed:
        assert other.id in [r.id for r in tracker.races.info]


def _restart_leaves_no_phantom(name: str, until: float, start_s: float, alone_from: float | None, **kw) -> None:
    """``name`` with the cameras starting at ``start_s`` (someone in the first background), to ``until``: no
    phantom over 2 s, no fall alarm, and (from ``alone_from``) one track, on the person."""
    run = run_scenario(name, until, alarms=True, start_s=start_s, warmup_s=start_s + 2.0, **kw)
    assert run.summary["longest_phantom_s"] < 2.0, run.summary
    assert not [a for a in run.alarms if a.get("kind") == "fall"], run.alarms
    if alone_from is not None:
        after = [tracks for t, tracks, _ in run.steps if t >= alone_from]
        assert after and all(len(tracks) == 1 for tracks in after)


def test_someone_who_sat_through_a_restart_leaves_no_phantom_when_they_get_up():
    """sit-armchair-getup from 15 s: the system starts while sam sits still in the armchair (the
    first background holds her).  At 44 s she gets up and walks off; her ghost in the armchair
    was published as a person for 29 s.  Capture heals it by her colours (in the background, not
    in the frame), the race on it dies with it: no phantom over 2 s, and no alarm."""
    _restart_leaves_no_phantom("sit-armchair-getup", 75.0, 15.0, 50.0, seed=0, capture={"beta_s": 15.0})


def test_someone_who_stood_at_a_counter_through_a_restart_leaves_no_ghost_to_fall():
    """day-in-the-flat from 300 s, seed 1: rose stands at the kitchen counter, before a striped wall, while the
    cameras start, and walks off at 351 s.  Her ghost healed in pieces; the strip she walked off through,
    whose outline was 1.7 times more an edge of the background than of the frame, stayed in one view, and
    the race on what the views left of it sank to 0.28 m: a fall confirmed at 363.7 s.  The rest of a
    ghost heals with it (CaptureParams.ghost_rest_s)."""
    _restart_leaves_no_phantom("day-in-the-flat", 372.0, 300.0, None, seed=1, rules={"fall": {"dwell_s": 10}})


@pytest.mark.parametrize("case", ["named, walked only there", "not named", "named, walked in from elsewhere", "named, no walk",
                                  "named in one view only", "named, walked in along one view's line of sight",
                                  "named, walked only there, lying"])
def test_a_race_with_the_rooms_colours_on_a_ghost_it_walked_along_loses_them_and_its_walk(case):
    """Capture names the races whose colours are the room's on what would otherwise be someone's colour
    ghost in their box, or on an outline ghost only their box keeps (``MaskFrame.room_colours``).  One
    named in two views, in each of which everywhere it has been since its walk began lies inside its
    person box, learnt them on the ghost and walked along it as it appeared: it loses its model and its
    walk (no longer travelled, capture's colour ghosts no longer spare the blob for it; no longer walked,
    outline ghosts heal under it; it dies with the ghost as any race that went nowhere).  A race not
    named, one that walked in from elsewhere (someone of the room's colours who lay down or fell by the
    ghost), one with no walk measured, one named in a single view, one that walked in along the line
    of sight of one of the two views naming it (inside its box there, not in the other's), and one on a
    body lying down (the lying probe found one under it: someone who fell) keep both."""
    from services.common.schema import ColourModel

    tracker = _tracker()
    point = np.array([2.0, 2.0, 0.8])
    info = tracker.races.found(np.tile(point, (5, 1)), 0.0, tracker.rng, tracker.sigma)
    info.confirmed = True
    cams = range(len(tracker.rig.ids))
    tracker.step(0.9, _frames(tracker, point, [], moving_in=cams))  # where the person is in each view
    assert info.person
    info.walked = info.travelled = True
    info.stature, info.stature_samples = 1.1, 12
    away = point[:2] - tracker.rig.cameras[0].center[:2]
    info.walk_from = {"named, walked in from elsewhere": np.array([4.0, 0.5]), "named, no walk": None,
                      "named, walked in along one view's line of sight": point[:2] + 1.5 * away / np.linalg.norm(away)
                      }.get(case, point[:2] + 0.1)
    info.colour, info.colour_learned_at = ColourModel(info.id, [(40, 60, 40, 150, 0, 140)]), 0.9
    frames = _frames(tracker, point, [], moving_in=cams)
    naming = {"not named": [], "named in one view only": tracker.rig.ids[:1]}.get(case, tracker.rig.ids[:2])
    for cid in naming:
        frames[cid] = dataclasses.replace(frames[cid], room_colours=[info.id])
    if case == "named, walked only there, lying":  # the lying probe finds a body under it
        probe = tracker.body.update

        def update(*args):
            probe(*args)
            info.body = np.array([1.1, 1.8, 2.9, 2.2])
        tracker.body.update = update
    tracker.step(1.0, frames)
    named = case == "named, walked only there"
    assert (info.colour is None) == named and info.colour_rejected == int(named)
    assert (info.walked, info.travelled, info.stature_samples > 0) == ((False,) * 3 if named else (True,) * 3)
    models = {m.race: m for m in tracker.colour_models()}
    assert models[info.id].still == named and models[info.id].travelled != named


@pytest.mark.parametrize("seed", [0, 1, 2, 4])
def test_someone_who_lay_on_a_sofa_through_a_restart_leaves_nothing_there_when_they_go(seed):
    """lie-sofa-high from 20 s: the system starts while ivan lies still on the sofa (the first background
    holds him).  At 45.6 s he sits up, stands and walks off; a race born on the ghost of where he lay
    learnt the sofa's colours there and slid along it as fast as a walk, and shielded the ghost: it was
    published on the sofa to the end of the scene.  Capture names that race (its colours are the room's
    on an outline ghost only its box keeps), which walked only along the ghost: it loses its model and
    walk, capture looks again at once, the ghost heals and the race dies with it: from 1.2 s after he
    stood up, one track, on him, and no fall alarm (waiting for ivan's own race to travel and learn his
    colours, for a colour ghost, took until 2.7 s after).  No phantom over 2 s: the race born on
    the ghost of his head end dies when that piece heals, though he sits up beside it (his own race
    follows him), rather than hopping onto the piece where his hips were as he leaves it."""
    run = run_scenario("lie-sofa-high", 55.0, alarms=True, start_s=20.0, warmup_s=22.0, seed=seed)
    assert run.summary["longest_phantom_s"] < 2.0, run.summary
    assert not [a for a in run.alarms if a.get("kind") == "fall"], run.alarms
    stood = min(t for t, _, truth in run.steps if t > 45.0 and truth[0]["posture"] == "standing")
    after = [(tracks, truth) for t, tracks, truth in run.steps if t >= stood + 1.2]
    assert after
    for tracks, truth in after:
        assert len(tracks) == 1
        assert np.hypot(tracks[0]["x"] - truth[0]["torso"][0], tracks[0]["y"] - truth[0]["torso"][1]) < 0.5


def test_a_view_judges_a_walk_only_as_far_as_it_sees_it():
    """Capture's naming (``_learnt_on_ghost``) asks each naming view whether everywhere the race has been
    since its walk began lies inside its person box.  A person box is clipped to the image; where the
    walk leaves the image, the view sees nothing of it there, and what it sees lies inside the box: the
    walk is judged by what the view sees (lie-sofa-high@20, seeds 4 and 5: the sofa runs off the bottom of
    one view, the walk of the race that slid along the ghost there failed that view's box by the rows
    under the image, and the race held the ghost for 12 s).  A walk that leaves the box inside the image
    is still no race's walk along a ghost."""
    tracker = _tracker()
    point = np.array([2.0, 2.0, 0.8])
    info = tracker.races.found(np.tile(point, (5, 1)), 0.0, tracker.rng, tracker.sigma)
    info.confirmed = True
    cams = range(len(tracker.rig.ids))
    tracker.step(0.9, _frames(tracker, point, [], moving_in=cams))
    frames = _frames(tracker, point, [], moving_in=cams)
    named = tracker.rig.ids[:2]
    for cid in named:
        frames[cid] = dataclasses.replace(frames[cid], room_colours=[info.id])
    tracker.step(1.0, frames)
    r = [i.id for i in tracker.races.info].index(info.id)
    own = dict(info.person)
    under = tracker.rig.cameras[0].center[:2]  # the floor under the first camera, out of its image (below it)
    info.walk_box = np.concatenate([np.minimum(point[:2], under), np.maximum(point[:2], under)])
    x0, y0, x1, y1 = info.walk_box
    z = tracker.races.position[r, 2]
    corners = np.array([[x0, y0, z], [x1, y0, z], [x0, y1, z], [x1, y1, z]])
    size = np.asarray(tracker.rig.size, float)
    for c, cid in enumerate(named):  # each view's person box: what it sees of the walk
        uv = tracker.rig.project_image(c, corners)
        if c == 0:
            assert ((uv < 0) | (uv >= size[c])).any(), uv  # the walk leaves the first view's image
        lo, hi = np.floor(np.clip(uv, 0, size[c] - 1).min(axis=0)), np.ceil(np.clip(uv, 0, size[c] - 1).max(axis=0)) + 1
        info.person[cid] = (int(lo[0]), int(lo[1]), int(min(size[c][0], hi[0])), int(min(size[c][1], hi[1])))
    assert tracker._learnt_on_ghost(r, info)
    info.person[named[1]] = own[named[1]]  # where the person is in the second view: the walk leaves it there
    assert not tracker._learnt_on_ghost(r, info)


@pytest.mark.parametrize("case", ["not walked", "walked only there", "walked somewhere", "walked only there, lying",
                                  "walked only there, walking"])
def test_a_race_with_no_colours_that_walked_only_where_it_is_is_still_for_outline_ghosts(case):
    """A confirmed race with no colour model is sent to capture as a model with only its person boxes, and
    ``still`` says whether capture's outline ghosts may heal under it.  One that walked, but only where it
    is (not travelled), and is not walking now, is still unless it is lying: with no colours, capture cannot
    name it, and such a race, born on someone as they set off from where they stood through a restart, fell
    back onto their ghost and kept it from healing (stand-restart-go@5 seed 3: a phantom of 17 s).  One that
    travelled (a person who came from elsewhere), lies on a body (someone who fell where they got up) or is
    walking (someone walking in, not 0.5 m from where their walk began yet: outline healing under them
    left fall-two-people a duplicate track) is not."""
    tracker = _tracker()
    point = np.array([2.0, 2.0, 0.8])
    info = tracker.races.found(np.tile(point, (5, 1)), 0.0, tracker.rng, tracker.sigma)
    info.confirmed = True
    tracker.step(0.9, _frames(tracker, point, [], moving_in=range(len(tracker.rig.ids))))
    assert info.person
    info.colour = None
    info.walked = case != "not walked"
    info.travelled = case == "walked somewhere"
    info.body = np.array([1.1, 1.8, 2.9, 2.2]) if case.endswith("lying") else None
    r = [i.id for i in tracker.races.info].index(info.id)
    tracker.races.velocity[r] = [0.5, 0.0, 0.0] if case.endswith("walking") else [0.05, 0.0, 0.0]
    (model,) = [m for m in tracker.colour_models() if m.race == info.id]
    assert not model.boxes and model.person == info.person
    assert model.still == (case in ("not walked", "walked only there"))
    assert model.lying == case.endswith("lying")  # capture keeps a lying person's box whatever else claims it


@pytest.mark.parametrize("seed", [3, 5])
def test_someone_who_stood_through_a_restart_and_walked_off_leaves_no_phantom(seed):
    """stand-restart-go from 5 s: rose and tom stand still while the cameras start and walk off.  Seed 3: a race
    born on tom as he set off fell back onto his ghost (it had walked with him, so capture kept the ghost for it)
    and a second stood where the rays through that ghost crossed tom's: a phantom of 16.7 s.  Seed 5: a race born
    on tom as he set off stopped on the line of sight through his ghost in two views, its colours not learnt, and
    its box kept the ghost (and the race born on it) for 8 s.  No phantom over 2 s, and no fall alarm."""
    _restart_leaves_no_phantom("stand-restart-go", 40.0, 5.0, None, seed=seed)
