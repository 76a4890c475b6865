"""A fall alarm follows the low body at a place, not a track id (docs/ALARMS.md, "a low body at a place").

Property-based: whatever the tracker does to the ids on a body lying still (deaths, births of
extra races on its legs, merges either way, silent tracks, gaps without any track shorter than
the hold, a helper walking past or kneeling by it), the alarm is confirmed once, one dwell after
the person reached the floor, and never cancelled; and a phantom (a young low race that dies
with nobody low left at the place) never gets an alarm confirmed.
"""
from __future__ import annotations

import math
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.alarm.engine import AlarmEngine

from .streams import LYING, STANDING, Person, fall, make_site, run, stream

DWELL = 20.0
FALL_AT = 6.0  # followed standing for 6 s first (a person walks before they fall)
TAKES = 0.8
FLOOR_REACHED = FALL_AT + TAKES * (STANDING - 0.45) / (STANDING - LYING)
END = FLOOR_REACHED + DWELL + 8.0
HZ = 10.0  # fewer samples per second than the tracker's 15 Hz: the same rules, a faster test
SITE = make_site(dwell_s=DWELL)
# make test: 60 examples, the same ones every run; ELDERCARE_PROPERTY_EXAMPLES=2000 (make fuzz) for a long, random search
_EXAMPLES = os.environ.get("ELDERCARE_PROPERTY_EXAMPLES")
PROPERTY = settings(max_examples=int(_EXAMPLES or 60), deadline=None, derandomize=_EXAMPLES is None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def fall_alarms(changes):
    return [c for c in changes if c.kind == "fall"]


@st.composite
def lying_body(draw):
    """The tracks a tracker could report on one body that falls at FALL_AT and lies still to END."""
    place = (draw(st.floats(1.8, 3.2)), draw(st.floats(0.9, 2.0)))  # the living room's middle, outside every zone
    axis = draw(st.floats(0.0, math.pi))
    people: list[Person] = []
    next_id = iter(range(1, 1000))
    # the body's main tracks, one after another: ids change, with gaps of no track between some of them
    t, first = 0.0, True
    while t < END:
        tid = next(next_id)
        life = draw(st.floats(0.5, 25.0))
        heights = fall(at=FALL_AT, takes=TAKES) if first else [(0.0, LYING)]
        jitter = draw(st.floats(0.0, 0.25))  # where on the torso the race sits
        xy = (place[0] + jitter * math.cos(axis), place[1] + jitter * math.sin(axis))
        dies = t + (max(life, FALL_AT + 2.0) if first else life)
        people.append(Person(tid, xy, heights, born=t, dies=dies if dies < END else None, silent=draw(st.booleans())))
        gap = draw(st.sampled_from([0.0, 0.0, 0.3, 1.0, 3.0, 8.0, 15.0]))  # 0: an id change in one iteration
        t, first = dies + gap, False
    # extra races born on its legs, living a few seconds
    for _ in range(draw(st.integers(0, 5))):
        born = draw(st.floats(FALL_AT + 1.0, END - 1.0))
        off = draw(st.floats(0.5, 0.9))
        xy = (place[0] + off * math.cos(axis), place[1] + off * math.sin(axis))
        dies = born + draw(st.floats(0.3, 8.0))
        people.append(Person(next(next_id), xy, [(0.0, LYING)], born=born, dies=dies if dies < END else None,
                             silent=draw(st.booleans())))
    # some deaths are merges into a track that lives on at that moment (the torso into a leg race, or back)
    for p in people:
        if p.dies is not None and not p.silent and draw(st.booleans()):
            alive = [o for o in people if o is not p and o.born < p.dies and (o.dies is None or o.dies > p.dies + 0.2)]
            if alive:
                p.merged_into = draw(st.sampled_from(alive)).id
    # a helper: walks past the body, or kneels by it for a while and walks off again
    if draw(st.booleans()):
        kneel = draw(st.floats(FALL_AT + 6.0, END - 8.0))
        low = draw(st.sampled_from([STANDING, 0.35]))  # 0.35: down on the floor beside the body
        hx, hy = place[0] + 0.4, place[1] + 0.3
        moves = [(0.0, 0.6, 3.0), (kneel - 2.0, hx, hy), (kneel + 5.0, hx, hy), (kneel + 8.0, 4.5, 0.8)]
        heights = [(0.0, STANDING), (kneel, STANDING), (kneel + 0.5, low), (kneel + 4.5, low), (kneel + 5.5, STANDING)]
        people.append(Person(900, (0.6, 3.0), heights, moves=moves))
    return people


@PROPERTY
@given(people=lying_body(), seed=st.integers(0, 3))
def test_a_body_lying_still_is_confirmed_once_at_the_dwell_whatever_the_ids_do(people, seed):
    engine = AlarmEngine(SITE)
    changes = fall_alarms(run(engine, stream(people, until=END, seed=seed, hz=HZ)))
    assert [c.state for c in changes] == ["suspected", "confirmed"], [(c.t, c.state, c.reason, c.track_ids) for c in changes]
    sus, conf = changes
    assert sus.alarm_id == conf.alarm_id
    assert abs(conf.t - (FLOOR_REACHED + DWELL)) <= 0.5, (conf.t, FLOOR_REACHED + DWELL)
    assert set(conf.track_ids) <= {p.id for p in people} and conf.track_ids[0] == 1


@st.composite
def phantom(draw):
    """A young race that goes low at a place and dies there (reported dead) with nobody low left;
    sometimes a second, shorter one beside it; sometimes a person standing or walking elsewhere."""
    place = (draw(st.floats(1.8, 3.2)), draw(st.floats(0.9, 2.0)))
    born = draw(st.floats(1.0, 10.0))
    life = draw(st.floats(0.4, 3.8))  # dies younger than lost_min_age_s (4 s)
    drop = draw(st.floats(0.0, 0.3))
    start_z = draw(st.sampled_from([LYING, 0.55, 0.9]))
    heights = [(0.0, start_z), (drop, LYING)]
    people = [Person(1, place, heights, born=born, dies=born + life)]
    if draw(st.booleans()):  # a second one on the same ghost, living within the first one's seconds
        b2 = born + draw(st.floats(0.0, life * 0.5))
        people.append(Person(2, (place[0] + 0.4, place[1]), [(0.0, LYING)], born=b2, dies=b2 + draw(st.floats(0.3, life * 0.5 + 0.3))))
    if draw(st.booleans()):  # someone standing across the room, or walking past the place
        moves = [(0.0, 4.5, 3.5), (born + 2.0, place[0] + 0.3, place[1] - 0.3), (born + 6.0, 0.8, 0.8)] if draw(st.booleans()) else []
        people.append(Person(5, (4.5, 3.5), [(0.0, STANDING)], moves=moves))
    if draw(st.booleans()):  # the phantom dies merged into the standing person's race
        alive = [p for p in people if p.id == 5]
        if alive:
            people[0].merged_into = 5
    return people


@PROPERTY
@given(people=phantom(), seed=st.integers(0, 3))
def test_a_phantom_never_gets_an_alarm_confirmed(people, seed):
    engine = AlarmEngine(SITE)
    until = max(p.dies or 0.0 for p in people) + DWELL + 10.0
    changes = fall_alarms(run(engine, stream(people, until=until, seed=seed, hz=HZ)))
    assert "confirmed" not in [c.state for c in changes], [(c.t, c.state, c.reason) for c in changes]
    assert engine.open_alarms() == []


# ---------------------------------------------------------------- the cases that broke, one by one
def test_the_torso_merged_into_a_young_leg_race_that_dies_keeps_the_dwell():
    # the unseen scene of the issue: races born on her legs; her torso's race merges into the
    # young leg race 8, which is lost a second later; a new race on her torso a second after that
    engine = AlarmEngine(make_site(dwell_s=60.0))
    people = [Person(2, (2.5, 1.5), fall(at=10.0), dies=45.0, merged_into=8),
              Person(3, (3.2, 1.5), [(0.0, LYING)], born=13.0, dies=16.0),
              Person(4, (3.3, 1.6), [(0.0, LYING)], born=20.0, dies=23.0, merged_into=2),
              Person(8, (3.2, 1.5), [(0.0, LYING)], born=42.0, dies=46.0),
              Person(10, (2.55, 1.5), [(0.0, LYING)], born=47.0),
              Person(11, (0.8, 3.0), [(0.0, STANDING), (30.0, STANDING), (31.0, 0.8)],  # the other person sits down
                     moves=[(0.0, 4.5, 0.8), (20.0, 0.8, 3.0)])]
    changes = fall_alarms(run(engine, stream(people, until=80.0)))
    floor = 10.0 + 0.8 * (STANDING - 0.45) / (STANDING - LYING)
    assert [c.state for c in changes] == ["suspected", "confirmed"], [(c.t, c.state, c.reason) for c in changes]
    assert abs(changes[1].t - (floor + 60.0)) <= 0.5
    assert changes[1].track_ids == [2, 3, 4, 8, 10] and changes[1].track_id == 10


def test_a_helper_kneeling_by_the_body_and_leaving_does_not_end_the_alarm():
    # her race merges into the kneeling helper's; the helper gets up and walks off
    engine = AlarmEngine(make_site(dwell_s=30.0))
    helper = Person(7, (0.8, 3.0), [(0.0, STANDING), (12.0, STANDING), (12.5, 0.35), (18.0, 0.35), (19.0, STANDING)],
                    moves=[(0.0, 0.8, 3.0), (11.0, 2.9, 1.8), (19.0, 2.9, 1.8), (22.0, 4.5, 0.8)])
    people = [Person(1, (2.5, 1.5), fall(at=4.0), dies=16.0, merged_into=7), helper]
    changes = fall_alarms(run(engine, stream(people, until=45.0)))
    assert [c.state for c in changes] == ["suspected", "confirmed"], [(c.t, c.state, c.reason) for c in changes]
    assert "track lost there" in changes[1].reason and 7 in changes[1].track_ids


def test_the_person_getting_up_after_their_tracks_changed_still_cancels():
    # ids churn on the body, then the last of its tracks rises and stays up: the person got up
    engine = AlarmEngine(make_site(dwell_s=30.0))
    people = [Person(1, (2.5, 1.5), fall(at=4.0), dies=9.0),
              Person(2, (2.6, 1.5), [(0.0, LYING)], born=9.0, dies=14.0, merged_into=3),
              Person(3, (2.9, 1.6), [(0.0, LYING), (16.0, LYING), (18.0, STANDING)], born=11.0)]
    changes = fall_alarms(run(engine, stream(people, until=45.0)))
    assert [c.state for c in changes] == ["suspected", "cancelled"], [(c.t, c.state, c.reason) for c in changes]
    assert changes[1].track_id == 3 and changes[1].track_ids == [1, 2, 3]


def test_two_people_down_at_once_are_two_alarms_each_with_its_own_tracks():
    engine = AlarmEngine(make_site(dwell_s=20.0))
    people = [Person(1, (1.2, 1.0), fall(at=3.0), dies=10.0), Person(3, (1.3, 1.0), [(0.0, LYING)], born=10.5),
              Person(2, (4.2, 3.0), fall(at=4.0), dies=12.0, merged_into=4), Person(4, (4.4, 3.1), [(0.0, LYING)], born=9.0)]
    changes = fall_alarms(run(engine, stream(people, until=40.0)))
    confirmed = [c for c in changes if c.state == "confirmed"]
    assert len(confirmed) == 2 and [c.state for c in changes].count("cancelled") == 0
    assert sorted(c.track_ids for c in confirmed) == [[1, 3], [2, 4]]


def test_a_swap_of_ids_between_the_body_and_a_helper_standing_beside_it_keeps_the_alarm():
    # at 15 s the tracker swaps the two ids: track 1 now follows the standing helper, 2 the body
    engine = AlarmEngine(make_site(dwell_s=30.0))
    body, helper = (2.5, 1.5), (3.0, 1.9)
    people = [Person(1, body, fall(at=4.0) + [(15.0, LYING), (15.1, STANDING)], moves=[(0.0, *body), (15.0, *body), (15.1, *helper),
                                                                                     (25.0, *helper), (28.0, 4.5, 0.8)]),
              Person(2, helper, [(0.0, STANDING), (15.0, STANDING), (15.1, LYING)], moves=[(0.0, *helper), (15.0, *helper), (15.1, *body)])]
    changes = fall_alarms(run(engine, stream(people, until=45.0)))
    floor = 4.0 + 0.8 * (STANDING - 0.45) / (STANDING - LYING)
    assert [c.state for c in changes] == ["suspected", "confirmed"], [(c.t, c.state, c.reason) for c in changes]
    assert abs(changes[1].t - (floor + 30.0)) <= 0.5 and changes[1].track_ids == [1, 2] and changes[1].track_id == 2


def test_a_helper_who_knelt_by_the_body_and_walks_off_does_not_take_the_place_with_them():
    # found by the property above: the body's race dies, a helper kneels there (the only track on it
    # now), gets up and walks off while their detector still says low (it needs getup_s): the place
    # must stay where the body lies, so the body's next race joins the same incident
    engine = AlarmEngine(make_site(dwell_s=DWELL))
    place = (2.0, 1.0)
    helper = Person(900, (0.6, 3.0), [(0.0, STANDING), (14.0, STANDING), (14.5, 0.35), (18.5, 0.35), (19.5, STANDING)],
                    moves=[(0.0, 0.6, 3.0), (12.0, 2.4, 1.3), (19.0, 2.4, 1.3), (22.0, 4.5, 0.8)])
    people = [Person(1, place, fall(at=FALL_AT, takes=TAKES), dies=9.0), Person(2, place, [(0.0, LYING)], born=21.0), helper]
    changes = fall_alarms(run(engine, stream(people, until=END, hz=HZ)))
    assert [c.state for c in changes] == ["suspected", "confirmed"], [(c.t, c.state, c.reason, c.track_ids) for c in changes]
    assert abs(changes[1].t - (FLOOR_REACHED + DWELL)) <= 0.5 and changes[1].track_ids == [1, 900, 2]
