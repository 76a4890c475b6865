"""Replay level: a real rendered scene through the real capture -> tracker cores, the alarm engine
reading the tracks after a tracker's identity churn on the lying body (tests/helpers/churn.py:
a race born on her legs, her torso's race merged into it, that young race lost, a gap, a new id).
The fall is confirmed one dwell after she reached the floor, once, and never cancelled."""
import pytest

from helpers.churn import LegRaceMerge
from services.alarm.engine import AlarmEngine
from services.replay.pipeline import RoomPipeline
from services.replay.simsite import site_for_simulation
from services.sim.world import Simulation

DWELL = 20.0


@pytest.mark.parametrize("scenario, seed", [("fall-two-people", 0), ("fall-sideways", 1)])
def test_a_leg_race_merging_with_the_torso_race_does_not_restart_the_dwell(scenario, seed):
    sim = Simulation(scenario, seed=seed)
    site = site_for_simulation(sim, rules={"fall": {"dwell_s": DWELL}})
    room = site.rooms[0].id
    pipe = RoomPipeline(site, room, seed=seed, alarms=False)
    engine = AlarmEngine(site)
    floor = next(e.t for e in sim.events() if e.kind == "reached_floor")
    churn = LegRaceMerge(t_birth=floor + 3.0, t_merge=floor + 6.0, t_die=floor + 7.0, t_new=floor + 8.5)
    changes = []
    for i in range(int(round((floor + DWELL + 3.0) * sim.fps))):
        t = sim.time(i)
        frames = {c: (None if sim.camera_failed(c, t) else sim.render(c, i).image) for c in sim.camera_ids}
        out = pipe.tracker.step(t, {c: pipe.captures[c].process(f, t, i + 1, pipe.models) if f is not None else None
                                    for c, f in frames.items()})
        pipe.models = out.models
        tracks, lost = churn.apply(t, out.tracks, out.lost)
        changes += [c for c in engine.observe(room, t, tracks, lost) + engine.tick(t) if c.kind == "fall"]
    assert churn.merged and churn.died, "the churn never happened: no track on the body"
    assert [c.state for c in changes] == ["suspected", "confirmed"], [(round(c.t, 2), c.state, c.reason, c.track_ids) for c in changes]
    assert abs(changes[1].t - (floor + DWELL)) <= 1.0, (changes[1].t, floor)
    assert {churn.body_id, churn.leg_id, churn.new_id} <= set(changes[1].track_ids)
