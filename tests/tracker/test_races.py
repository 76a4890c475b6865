import numpy as np
import pytest

from services.common.config import TrackerParams
from services.tracker.races import Races


def make(n_races=2, size=50):
    races = Races(size, np.zeros(3), np.array([5.0, 4.0, 2.6]))
    rng = np.random.default_rng(0)
    for k in range(n_races):
        races.found(np.array([[1.0 + 2 * k, 2.0, 1.0]]), 0.0, rng, np.array([0.1, 0.1, 0.1]))
    return races, rng


def test_position_is_the_fitness_weighted_mean():
    races, _ = make(1, 4)
    races.pop[0] = [[0, 0, 0], [2, 0, 0], [4, 0, 0], [9, 9, 9]]
    races.fit[0] = [1.0, 1.0, 0.5, 0.0]
    races.update_positions(0.1, floor=0.0)
    np.testing.assert_allclose(races.position[0], [(0 + 2 + 2) / 2.5, 0, 0])


def test_elitism_keeps_the_best_unchanged_and_thermal_noise_surrounds_them():
    races, rng = make(2)
    races.fit[:] = rng.random(races.fit.shape)
    best = races.pop[np.arange(2), races.fit.argmax(axis=1)].copy()
    races.next_generation(rng, 0.3, np.array([0.05, 0.05, 0.05]), floor=0.04)
    np.testing.assert_allclose(races.pop[:, 0], best)
    assert races.pop.shape == (2, 50, 3)
    spread = np.linalg.norm(races.pop - races.pop[:, :1], axis=2).max()
    assert spread < 1.0


def test_confine_takes_fitness_from_individuals_that_strayed():
    races, _ = make(1, 3)
    races.update_positions(0.0, 0.0)
    races.pop[0] = [races.position[0], races.position[0] + [0.2, 0, 0], races.position[0] + [2.0, 0, 0]]
    races.fit[0] = 1.0
    races.confine(0.5, 0.1)
    assert races.fit[0].tolist() == [1.0, 1.0, 0.0]


def test_a_still_race_is_held_at_its_anchor():
    races, _ = make(1, 3)
    races.update_positions(0.0, 0.0)
    races.info[0].anchor = races.position[0, :2].copy()
    races.pop[0] = [races.position[0], races.position[0] + [0.2, 0, 0], races.position[0] + [0.05, 0, 0]]
    races.fit[0] = 1.0
    races.confine(0.5, 0.1)
    assert races.fit[0].tolist() == [1.0, 0.0, 1.0]


def test_explorers_near_a_race_replace_its_worst_individuals_when_fitter():
    races, _ = make(1, 8)
    races.update_positions(0.0, 0.0)
    races.fit[0] = np.linspace(0.1, 0.8, 8)
    explorers = np.array([races.position[0] + [0.1, 0, 0], races.position[0] + [3.0, 0, 0]])
    races.inject(explorers, np.array([0.95, 0.99]), radius=0.6)
    assert races.fit[0].max() == pytest.approx(0.95)  # the near one came in, the far one did not
    assert 0.99 not in races.fit[0]
    np.testing.assert_allclose(races.pop[0, 0], explorers[0])  # it took the worst slot


def test_paper_values_are_the_defaults():
    p = TrackerParams()
    assert (p.explorers, p.race_size, p.colour_bin_fraction, p.neighbourhood_px) == (400, 50, 0.35, 5)


@pytest.mark.parametrize("kwargs, message", [({"race_size": 1}, "at least 2")])
def test_bad_parameters_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Races(kwargs["race_size"], np.zeros(3), np.ones(3))


def test_the_tracker_service_starts_its_track_ids_somewhere_new_at_each_start():
    """The alarm follows a fallen person's place by the ids of its tracks: a restarted tracker that began
    at 1 again made the first person it saw (the carer walking in) the fallen person, whose standing
    up cancelled the fall. The replay's and the tests' cores still begin at 1."""
    from services.tracker.service import TRACK_ID_SPAN, first_track_id

    firsts = [first_track_id() for _ in range(64)]
    assert len(set(firsts)) == 64 and all(1 <= f <= TRACK_ID_SPAN for f in firsts)
    races = Races(8, np.zeros(3), np.array([4.0, 4.0, 2.5]), first_id=firsts[0])
    rng = np.random.default_rng(0)
    a = races.found(np.array([[1.0, 1.0, 1.0]]), 0.0, rng, np.full(3, 0.05))
    b = races.found(np.array([[3.0, 3.0, 1.0]]), 0.0, rng, np.full(3, 0.05))
    assert (a.id, b.id) == (firsts[0], firsts[0] + 1)
    assert Races(8, np.zeros(3), np.array([4.0, 4.0, 2.5])).found(np.array([[1.0, 1.0, 1.0]]), 0.0, rng, np.full(3, 0.05)).id == 1


def test_a_track_is_never_published_with_a_negative_age():
    """A step back of the clock under a running tracker had given every track a negative age, which the
    schema refuses: every tracks message with the fallen person's track was dropped by the alarm. The
    service's clock does not step (services/common/clock.py); the age is never negative either way."""
    from services.common.messages import decode, encode
    from services.common.schema import Tracks
    from services.replay.pipeline import RoomPipeline
    from services.replay.simsite import site_for_simulation
    from services.sim.world import Simulation
    sim = Simulation("walk", seed=0)
    site = site_for_simulation(sim)
    core = RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False).tracker
    core.races.found(np.array([[1.0, 1.0, 1.0]]), 1000.0, core.rng, core.sigma).confirmed = True
    core._t_prev = 700.0  # the clock stepped back 300 s
    [track] = core.tracks()
    assert track.age_s == 0.0
    msg = Tracks(room="living", tracks=[track.to_dict()])
    assert decode(encode(msg), Tracks).tracks[0]["age_s"] == 0.0
