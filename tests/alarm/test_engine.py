"""Every rule of the alarm core on synthetic track streams (15 Hz, noisy)."""
import numpy as np
import pytest

from services.alarm.engine import AlarmEngine
from services.alarm.lifecycle import TransitionError
from services.common.schema import Track

from .streams import CROUCHING, LYING, SITTING, STANDING, Person, fall, make_site, run, stream

MID = (2.5, 1.5)  # the middle of the living room, outside every zone
SOFA = (1.3, 3.4)  # inside the sofa rest zone


def states(changes, alarm_id=None):
    return [c.state for c in changes if alarm_id is None or c.alarm_id == alarm_id]


@pytest.fixture
def engine():
    return AlarmEngine(make_site(dwell_s=20.0))


def test_fall_is_suspected_then_confirmed_when_the_dwell_has_elapsed(engine):
    changes = run(engine, stream([Person(1, MID, fall(at=3.0))], until=30.0))
    assert states(changes) == ["suspected", "confirmed"]
    sus, conf = changes
    assert sus.alarm_id == conf.alarm_id and sus.kind == "fall" and sus.track_id == 1 and sus.room == "living"
    floor_reached = 3.0 + 0.8 * (STANDING - 0.45) / (STANDING - LYING)  # where the drop crosses 0.45 m
    assert abs(sus.started - floor_reached) < 0.3
    assert sus.t - floor_reached < 0.5  # a fast descent: suspected at once
    assert "fast descent" in sus.reason
    assert abs(conf.t - (sus.started + 20.0)) < 0.1
    assert conf.z is not None and conf.z < 0.45 and abs(conf.x - MID[0]) < 0.1
    assert [a.alarm_id for a in engine.open_alarms()] == [sus.alarm_id]


def test_slow_sinking_to_the_floor_is_suspected_from_the_median_height(engine):
    knots = [(0.0, STANDING), (2.0, STANDING), (8.0, LYING)]  # 6 s to get down: no fast descent
    changes = run(engine, stream([Person(1, MID, knots)], until=40.0))
    assert states(changes) == ["suspected", "confirmed"]
    assert "fast descent" not in changes[0].reason
    crossed = 2.0 + 6.0 * (STANDING - 0.45) / (STANDING - LYING)
    assert abs(changes[0].started - crossed) < 0.5
    assert abs(changes[1].t - (crossed + 20.0)) < 0.6


@pytest.mark.parametrize("z", [STANDING, SITTING, CROUCHING])
def test_standing_sitting_and_crouching_for_minutes_raise_nothing(engine, z):
    knots = [(0.0, STANDING), (2.0, STANDING), (3.0, z)]
    assert run(engine, stream([Person(1, MID, knots, noise=0.05)], until=90.0)) == []


def test_bending_down_to_pick_something_up_raises_nothing(engine):
    knots = [(0.0, STANDING), (2.0, STANDING), (3.0, 0.5), (4.5, 0.5), (5.5, STANDING)]
    assert run(engine, stream([Person(1, MID, knots)], until=30.0)) == []


@pytest.mark.parametrize("seed", range(4))
def test_noise_across_the_threshold_while_crouching_changes_nothing(engine, seed):
    # crouching at 0.55 m with noise 0.08 m for 80 s: over a hundred single samples fall below 0.45 m
    frames = stream([Person(1, MID, [(0.0, STANDING), (1.0, STANDING), (3.0, 0.55)], noise=0.08)], until=80.0, seed=seed)
    assert sum(1 for f in frames for tr in f.tracks if tr.z < 0.45) > 100
    assert run(engine, frames) == []


def test_noisy_samples_above_the_threshold_do_not_cancel_a_lying_person(engine):
    # lying at 0.3 m with noise 0.1 m: samples poke above 0.45 and even 0.6 m
    frames = stream([Person(1, MID, fall(at=2.0, z_to=0.3), noise=0.1)], until=30.0, seed=5)
    assert sum(1 for f in frames[60:] for tr in f.tracks if tr.z > 0.6) > 0
    assert states(run(engine, frames)) == ["suspected", "confirmed"]


def test_getting_up_before_the_dwell_cancels_the_suspected_alarm(engine):
    changes = run(engine, stream([Person(1, MID, fall(at=2.0, up_at=10.0))], until=40.0))
    assert states(changes) == ["suspected", "cancelled"]
    assert changes[0].alarm_id == changes[1].alarm_id
    assert 12.0 < changes[1].t < 15.5  # up at 12 s, + getup_s and the median's lag
    assert engine.open_alarms() == []


def test_getting_up_after_confirmation_resolves_the_alarm(engine):
    changes = run(engine, stream([Person(1, MID, fall(at=2.0, up_at=30.0))], until=40.0))
    assert states(changes) == ["suspected", "confirmed", "resolved"]
    assert "up again" in changes[-1].reason


def test_lying_on_the_sofa_rest_zone_raises_nothing(engine):
    knots = [(0.0, STANDING), (2.0, STANDING), (3.0, SITTING), (6.0, SITTING), (7.0, 0.35)]
    assert run(engine, stream([Person(1, SOFA, knots)], until=90.0)) == []


def test_a_fall_just_outside_the_sofa_is_an_alarm(engine):
    changes = run(engine, stream([Person(1, (1.3, 2.6), fall(at=2.0))], until=30.0))
    assert states(changes) == ["suspected", "confirmed"]


def test_rolling_off_the_sofa_onto_the_floor_starts_the_dwell_when_leaving_the_zone(engine):
    moves = [(0.0, *SOFA), (20.0, *SOFA), (21.0, 1.3, 2.4)]  # lying on the sofa, then on the floor beside it
    person = Person(1, SOFA, [(0.0, 0.35)], moves=moves)
    changes = run(engine, stream([person], until=50.0))
    assert states(changes) == ["suspected", "confirmed"]
    assert 20.0 < changes[0].started < 22.0
    assert abs(changes[1].t - changes[0].started - 20.0) < 0.1


def test_a_track_lost_while_low_keeps_the_alarm_running_to_confirmation(engine):
    frames = stream([Person(1, MID, fall(at=2.0), dies=6.0)], until=30.0)
    changes = run(engine, frames)
    assert states(changes) == ["suspected", "confirmed"]
    assert "track lost" in changes[1].reason
    assert abs(changes[1].t - changes[0].started - 20.0) < 0.1


def test_a_track_lost_on_its_way_down_raises_a_suspected_alarm(engine):
    # behind the sofa: the track dies mid-fall, before the median is low
    frames = stream([Person(1, MID, fall(at=5.0, takes=1.0), dies=5.7)], until=33.0)
    changes = run(engine, frames)
    assert states(changes) == ["suspected", "confirmed"]
    assert "lost near the floor" in changes[0].reason


def test_a_track_of_a_few_seconds_lost_on_its_way_down_raises_nothing(engine):
    # a race born on a ghost (someone just walked off a spot the background held) sinks as the
    # ghost heals and dies: followed for less than lost_min_age_s (4 s), it was nobody
    frames = stream([Person(1, MID, fall(at=1.0, takes=2.0), dies=2.6)], until=70.0)
    assert run(engine, frames) == []
    # the same, followed for 5 s before it sank: a person lost on the way down
    frames = stream([Person(2, MID, fall(at=4.0, takes=2.0), dies=5.6)], until=70.0)
    assert states(run(engine, frames)) == ["suspected", "confirmed"]


def test_a_track_of_a_few_seconds_that_went_low_and_is_lost_cancels_its_suspected_fall(engine):
    # cross-3: a race born on the ghost of two people crossing while the background was learnt
    # sank to 0.2 m within a second and died 2 s later; its lost-while-low alarm was confirmed
    frames = stream([Person(1, MID, fall(at=0.3, takes=0.5), dies=3.0)], until=70.0)
    changes = run(engine, frames)
    assert states(changes) == ["suspected", "cancelled"]
    assert "few seconds" in changes[-1].reason
    # a fallen person followed for longer keeps the alarm when lost (as above)
    frames = stream([Person(2, MID, fall(at=3.0, takes=0.5), dies=6.0)], until=70.0)
    assert states(run(engine, frames)) == ["suspected", "confirmed"]


def test_a_track_of_a_few_seconds_that_went_low_unseen_and_died_raises_nothing(engine):
    # cross-3 again: the race on the crossing's ghost was published for 0.3 s, sinking to 0.35 m,
    # then had no evidence (unpublished) until it died 1.5 s later: the dead track, low and a
    # second old, opened a 'track lost near the floor' alarm, confirmed 10 s later
    low = [(0.0, 0.55), (0.3, 0.35)]  # born low (no fast descent: nothing suspected before it went unseen)
    frames = stream([Person(1, MID, low, unseen_from=0.5, dies=2.0)], until=70.0)
    assert run(engine, frames) == []
    # followed for longer, the same is a person lost near the floor
    frames = stream([Person(2, MID, [(0.0, 0.55), (4.0, 0.55), (4.3, 0.35)], unseen_from=4.5, dies=6.0)], until=70.0)
    assert states(run(engine, frames)) == ["suspected", "confirmed"]


def test_a_track_lost_in_a_door_zone_on_its_way_down_left_the_room():
    door = {"id": "hall", "kind": "door", "min": [MID[0] - 0.5, MID[1] - 0.5], "max": [MID[0] + 0.5, MID[1] + 0.5]}
    site = make_site(zones={"living": [door]}, dwell_s=20.0)
    engine = AlarmEngine(site)
    assert run(engine, stream([Person(1, MID, fall(at=5.0, takes=1.0), dies=5.7)], until=70.0)) == []
    # a race that drops fast in the doorway and is lost at once: the suspected alarm is cancelled
    engine = AlarmEngine(site)
    changes = run(engine, stream([Person(1, MID, fall(at=5.0, takes=0.3), dies=5.8)], until=70.0))
    assert states(changes) == ["suspected", "cancelled"] and changes[-1].reason == "left through the door"
    # but someone who lay low in the doorway before the track was lost did fall there
    engine = AlarmEngine(site)
    changes = run(engine, stream([Person(1, MID, fall(at=5.0, takes=1.0), dies=12.0)], until=70.0))
    assert states(changes) == ["suspected", "confirmed"]


def test_a_standing_track_that_is_lost_raises_nothing(engine):
    assert run(engine, stream([Person(1, MID, [(0.0, STANDING)], dies=5.0)], until=80.0)) == []


def test_a_silent_track_counts_as_lost(engine):
    frames = stream([Person(1, MID, fall(at=2.0))], until=6.0)
    changes = run(engine, frames) + engine.tick(12.0)  # the tracker stopped reporting
    assert states(changes) == ["suspected"]
    assert engine.rooms["living"].watches == {}
    assert states(engine.tick(changes[0].started + 20.0)) == ["confirmed"]


def test_the_lost_person_reappearing_nearby_and_standing_up_cancels_the_alarm(engine):
    people = [Person(1, MID, fall(at=2.0), dies=5.0),
              Person(2, (MID[0] + 0.4, MID[1]), [(0.0, LYING), (9.0, LYING), (11.0, STANDING)], born=8.0)]
    changes = run(engine, stream(people, until=40.0))
    assert states(changes) == ["suspected", "cancelled"]
    assert changes[-1].track_id == 2


def test_someone_else_walking_past_a_lost_low_person_does_not_cancel_the_alarm(engine):
    carer = Person(2, (4.0, 1.0), [(0.0, STANDING)], moves=[(0.0, 4.0, 1.0), (8.0, MID[0] + 0.3, MID[1]), (30.0, MID[0] + 0.3, MID[1])])
    changes = run(engine, stream([Person(1, MID, fall(at=2.0), dies=5.0), carer], until=30.0))
    assert states(changes) == ["suspected", "confirmed"]


def test_two_people_one_falls_gives_one_alarm_on_the_right_track(engine):
    people = [Person(7, (1.0, 1.0), [(0.0, STANDING)]),
              Person(8, (3.5, 2.0), fall(at=4.0)),
              Person(9, (2.0, 3.0), [(0.0, STANDING), (3.0, SITTING)])]
    changes = run(engine, stream(people, until=35.0))
    assert states(changes) == ["suspected", "confirmed"]
    assert {c.track_id for c in changes} == {8}
    assert abs(changes[1].x - 3.5) < 0.1 and abs(changes[1].y - 2.0) < 0.1


def test_samples_out_of_order_are_dropped_and_counted(engine):
    rng = np.random.default_rng()
    engine.observe("living", 10.0, [Person(1, MID, [(0, STANDING)]).at(10.0, rng)], [])
    engine.observe("living", 9.0, [Person(1, MID, [(0, LYING)], noise=0).at(9.0, rng)], [])
    assert engine.dropped_samples == 1


def test_an_unknown_room_is_refused_with_its_name(engine):
    with pytest.raises(KeyError, match="no room 'attic'"):
        engine.observe("attic", 0.0, [], [])


# ------------------------------------------------------------ acknowledging
def test_ack_then_getting_up_resolves(engine):
    frames = stream([Person(1, MID, fall(at=2.0, up_at=40.0))], until=50.0)
    changes = run(engine, frames[:400])
    aid = changes[0].alarm_id
    ack = engine.ack(aid, frames[400].t, "ana")
    assert ack.state == "acknowledged" and ack.by == "ana"
    changes += [ack] + run(engine, frames[400:])
    assert states(changes) == ["suspected", "confirmed", "acknowledged", "resolved"]


def test_an_acknowledged_suspected_alarm_is_not_confirmed_later(engine):
    frames = stream([Person(1, MID, fall(at=2.0))], until=40.0)
    changes = run(engine, frames[:60])
    engine.ack(changes[0].alarm_id, frames[60].t, "ana")
    assert run(engine, frames[60:]) == []


def test_a_carer_resolving_while_the_person_still_lies_raises_no_new_alarm(engine):
    frames = stream([Person(1, MID, fall(at=2.0, up_at=60.0)), ], until=80.0)
    changes = run(engine, frames[:450])
    res = engine.resolve(changes[0].alarm_id, frames[450].t, "ana")
    assert res.state == "resolved" and engine.open_alarms() == []
    assert run(engine, frames[450:]) == []


def test_a_person_who_falls_again_after_getting_up_gets_a_new_alarm(engine):
    knots = fall(at=2.0, up_at=8.0) + [(20.0, STANDING), (20.8, LYING)]
    changes = run(engine, stream([Person(1, MID, knots)], until=50.0))
    assert states(changes) == ["suspected", "cancelled", "suspected", "confirmed"]
    assert changes[0].alarm_id != changes[2].alarm_id


def test_acking_a_closed_or_unknown_alarm_is_refused(engine):
    changes = run(engine, stream([Person(1, MID, fall(at=2.0, up_at=6.0))], until=20.0))
    assert states(changes) == ["suspected", "cancelled"]
    with pytest.raises(KeyError, match="no open alarm"):
        engine.ack(changes[0].alarm_id, 21.0, "ana")
    with pytest.raises(KeyError):
        engine.resolve("fall-living-nope", 21.0, "ana")


def test_acking_twice_is_a_transition_error(engine):
    changes = run(engine, stream([Person(1, MID, fall(at=2.0))], until=5.0))
    engine.ack(changes[0].alarm_id, 5.0, "ana")
    with pytest.raises(TransitionError, match="is acknowledged"):
        engine.ack(changes[0].alarm_id, 6.0, "luis")


# --------------------------------------------------------------- restoring
def test_restored_suspected_alarm_is_confirmed_on_time_and_relinks_to_its_track():
    site = make_site(dwell_s=20.0)
    frames = stream([Person(3, MID, fall(at=2.0))], until=30.0)
    first = AlarmEngine(site)
    sus = run(first, frames[:90])
    assert states(sus) == ["suspected"]
    second = AlarmEngine(site)  # a restart: state from storage only
    second.restore([sus[0]], next_seq=1)
    changes = run(second, frames[120:])
    assert states(changes) == ["confirmed"] and changes[0].alarm_id == sus[0].alarm_id
    assert abs(changes[0].t - (sus[0].started + 20.0)) < 0.1
    w = second.rooms["living"].watches[3]
    assert w.role == "body" and w.incident.alarm == sus[0].alarm_id and w.incident.track_ids == [3]
    new = run(second, stream([Person(4, (1.0, 1.0), fall(at=0.5))], until=3.0))
    assert new and new[0].alarm_id != sus[0].alarm_id


def test_a_restored_alarm_stored_by_a_clock_ahead_is_confirmed_a_dwell_after_the_restart_at_the_latest():
    """The run that stored it had a clock 1800 s ahead (the wall stepped back under its steady clock):
    its times after now are taken as now, not a dwell that would end 30 minutes late."""
    site = make_site(dwell_s=20.0)
    frames = stream([Person(3, MID, fall(at=2.0))], until=40.0)
    first = AlarmEngine(site)
    sus = run(first, frames[:90], t0=1800.0)
    assert states(sus) == ["suspected"]
    second = AlarmEngine(site)
    second.restore([sus[0]], next_seq=1, now=frames[90].t)
    changes = run(second, frames[90:])
    assert states(changes) == ["confirmed"] and changes[0].t <= frames[90].t + 20.0 + 0.5


def test_a_track_of_a_restored_places_id_elsewhere_in_the_room_is_not_its_person():
    """After a restart a place follows the ids of its tracks; a track of such an id far from it (the
    carer walking in, had a restarted tracker given the same ids again) does not carry it, and its
    standing up does not end the fall: it is confirmed at the dwell."""
    site = make_site(dwell_s=20.0)
    first = AlarmEngine(site)
    sus = run(first, stream([Person(1, MID, fall(at=2.0))], until=6.0))
    assert states(sus) == ["suspected"]
    second = AlarmEngine(site)
    second.restore([sus[0]], next_seq=1)
    carer = (MID[0] + 2.8, MID[1])
    changes = run(second, stream([Person(1, carer, [(0.0, STANDING)])], until=40.0), t0=8.0)
    assert states(changes) == ["confirmed"] and changes[0].alarm_id == sus[0].alarm_id
    assert second.rooms["living"].watches[1].incident is None


def test_the_race_a_restored_place_followed_carries_it_wherever_it_is_if_it_is_older_than_the_restart():
    """The alarm service alone restarted while the person got up and walked 1.5 m: their race (its id,
    its age) goes on; standing, it ends the fall (not confirmed for someone who is up)."""
    site = make_site(dwell_s=20.0)
    first = AlarmEngine(site)
    sus = run(first, stream([Person(1, MID, fall(at=2.0))], until=6.0))
    second = AlarmEngine(site)
    second.restore([sus[0]], next_seq=1)
    up = (MID[0] + 1.5, MID[1])
    changes = []
    for k in range(15 * 10):
        t = 8.0 + k / 15
        changes += second.observe("living", t, [Track(1, *up, STANDING, age_s=t)], []) + second.tick(t)
    assert states(changes) == ["cancelled"] and changes[0].alarm_id == sus[0].alarm_id


def test_a_fast_dip_that_does_not_stay_on_the_floor_is_withdrawn(engine):
    # a quick deep bend: 0.6 m down in half a second, a moment below the threshold, then crouching
    knots = [(0.0, STANDING), (2.0, STANDING), (2.5, 0.35), (2.8, 0.35), (3.0, 0.55)]
    changes = run(engine, stream([Person(1, MID, knots, noise=0.0)], until=80.0))
    assert states(changes) == ["suspected", "cancelled"]
    assert "did not end on the floor" in changes[1].reason
    assert changes[1].t - changes[0].t < 3.0


# ------------------------------------------ several tracks on one lying person
def test_several_tracks_on_one_lying_person_give_one_alarm(engine):
    # the tracker follows a lying body (1.7 m long) with tracks at its hips and its shoulders, and re-creates some
    people = [Person(1, (2.6, 2.0), fall(at=2.0)),
              Person(2, (3.4, 2.0), fall(at=2.1), dies=12.0),
              Person(3, (3.2, 2.05), [(0.0, LYING)], born=14.0)]
    changes = run(engine, stream(people, until=40.0))
    assert states(changes) == ["suspected", "confirmed"]
    assert len({c.alarm_id for c in changes}) == 1


def test_the_alarm_goes_on_while_a_second_track_still_lies_there(engine):
    # one of two tracks on the person floats up (a tracker artefact): the other still says lying
    people = [Person(1, (2.6, 2.0), fall(at=2.0, up_at=8.0)), Person(2, (3.3, 2.0), fall(at=2.1))]
    changes = run(engine, stream(people, until=40.0))
    assert states(changes) == ["suspected", "confirmed"]
    assert changes[-1].track_id == 2


def test_two_people_falling_far_apart_give_two_alarms(engine):
    people = [Person(1, (1.0, 1.0), fall(at=2.0)), Person(2, (4.0, 3.0), fall(at=3.0))]
    changes = run(engine, stream(people, until=40.0))
    assert sorted(states(changes)) == ["confirmed", "confirmed", "suspected", "suspected"]
    assert {c.track_id for c in changes if c.state == "confirmed"} == {1, 2}


def test_a_lying_track_merged_into_another_lying_one_hands_it_the_alarm(engine):
    # two races on the fallen person; the one with the alarm merges into the other, which then gets up
    people = [Person(1, (2.6, 2.0), fall(at=2.0), dies=8.0, merged_into=2),
              Person(2, (2.9, 2.0), fall(at=2.0, up_at=12.0), born=3.0)]
    changes = run(engine, stream(people, until=40.0))
    assert states(changes) == ["suspected", "cancelled"], changes
    assert changes[-1].track_id == 2 and 14.0 <= changes[-1].t <= 16.5


def test_a_lying_track_merged_into_a_standing_one_keeps_the_alarm(engine):
    # a helper kneels by the fallen person and their races merge: the standing one must not cancel it
    people = [Person(1, (2.6, 2.0), fall(at=2.0), dies=8.0, merged_into=2),
              Person(2, (2.8, 2.0), [(0.0, STANDING)], born=4.0)]
    changes = run(engine, stream(people, until=40.0))
    assert states(changes) == ["suspected", "confirmed"], changes


def test_a_track_that_went_silent_does_not_inherit_the_alarm_of_one_getting_up(engine):
    # a short-lived race where the legs lay stops being reported (merged, say) just before the
    # person's own track counts as up: it is no evidence that anybody still lies there
    people = [Person(1, (2.0, 2.0), fall(at=2.0, up_at=12.0)),
              Person(2, (2.9, 2.0), [(0.0, LYING)], born=10.0, dies=13.5, silent=True)]
    changes = run(engine, stream(people, until=40.0))
    first = changes[0].alarm_id
    assert states(changes, first) == ["suspected", "cancelled"], changes
    assert [c.track_id for c in changes if c.alarm_id == first] == [1, 1]
    # the silent track itself is, once it times out, a track lost near the floor: an alarm of its own
    assert [(c.track_id, c.state) for c in changes if c.alarm_id != first][:1] == [(2, "suspected")]


def test_a_low_track_that_rose_and_merged_into_a_standing_one_hands_over_its_alarm(engine):
    # a short-lived race on the floor (the ghost of someone's legs, say) goes low, then rises
    # onto the person standing nearby and merges into them: nobody lies there, nothing to confirm
    people = [Person(1, (2.6, 2.0), [(0.0, LYING), (4.0, LYING), (5.0, STANDING)], dies=6.0, merged_into=2),
              Person(2, (2.8, 2.0), [(0.0, STANDING)])]
    changes = run(engine, stream(people, until=40.0))
    assert states(changes) == ["suspected", "cancelled"], changes


def test_the_simulators_sites_mark_each_door_reaching_out_through_it():
    from services.replay.simsite import site_for_simulation
    from services.sim.world import Simulation

    room = site_for_simulation(Simulation("day-in-the-flat")).rooms[0]
    door = next(z for z in room.zones if z.kind == "door")  # the hall door, south wall at x = 6.2
    inside = lambda x, y: door.min[0] <= x <= door.max[0] and door.min[1] <= y <= door.max[1]  # noqa: E731
    assert inside(6.17, -0.02) and inside(6.2, 0.5)  # where the visitor's track was last seen leaving; the threshold
    assert not inside(6.2, 1.2) and not inside(4.5, 0.1)
