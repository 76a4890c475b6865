"""Alarms on simulated scenarios: the real capture -> tracker -> alarm cores in lockstep (what
`eldercare replay` runs).  The dwell is shortened (10 s, 30 s for fall-and-get-up) so the scenes
stay short; the rule is the same."""
import pytest

from helpers.simrun import run_scenario

DWELL = 10.0


def event_time(run, kind, person="anna"):
    return next(e.t for e in run.sim.events() if e.kind == kind and e.person == person)


def alarms(run, state=None, kind="fall"):
    return [a for a in run.alarms if a["kind"] == kind and (state is None or a["state"] == state)]


@pytest.mark.parametrize("scenario", ["fall-forward", "fall-backward", "fall-sideways"])
def test_a_fall_is_confirmed_one_dwell_after_reaching_the_floor(scenario):
    run = run_scenario(scenario, 6.9 + DWELL + 3, alarms=True, rules={"fall": {"dwell_s": DWELL}})
    floor = event_time(run, "reached_floor")
    confirmed = alarms(run, "confirmed")
    assert len(confirmed) == 1, run.alarms
    assert abs(confirmed[0]["t"] - (floor + DWELL)) <= 1.0, (confirmed[0], floor)
    assert confirmed[0]["z"] < 0.45


def test_a_fall_half_hidden_behind_the_sofa_is_confirmed():
    run = run_scenario("fall-behind-sofa", 7.0 + DWELL + 3, alarms=True, rules={"fall": {"dwell_s": DWELL}})
    floor = event_time(run, "reached_floor")
    confirmed = alarms(run, "confirmed")
    assert len(confirmed) == 1, run.alarms
    assert abs(confirmed[0]["t"] - (floor + DWELL)) <= 1.0


def test_getting_up_after_the_background_absorbed_a_sitter_raises_no_alarm():
    # the paper's update (beta, 4 min; 15 s here) absorbs the sitter; their legs must leave no
    # ghost on the floor that a race could take for someone lying there
    run = run_scenario("sit-armchair-getup", 75, alarms=True, rules={"fall": {"dwell_s": DWELL}}, capture={"beta_s": 15.0})
    assert alarms(run, "confirmed") == [], run.alarms
    assert run.summary["longest_false_track_s"] <= 3.0


@pytest.mark.parametrize("scenario, seconds", [("crouch-pickup", 25), ("lie-bed", 45), ("lie-sofa", 45)])
def test_ordinary_life_raises_no_alarm(scenario, seconds):
    run = run_scenario(scenario, seconds, alarms=True, rules={"fall": {"dwell_s": DWELL}})
    assert alarms(run, "confirmed") == [], run.alarms


def test_a_fall_followed_by_getting_up_is_cancelled_not_confirmed():
    run = run_scenario("fall-getup", 36, alarms=True, rules={"fall": {"dwell_s": 30.0}})
    states = [a["state"] for a in alarms(run)]
    assert "confirmed" not in states, run.alarms
    assert states and states[0] == "suspected" and states[-1] == "cancelled", run.alarms
    assert alarms(run, "cancelled")[0]["t"] > event_time(run, "got_up")


def test_two_people_one_falls_gives_one_alarm_on_the_right_person():
    run = run_scenario("fall-two-people", 9.0 + DWELL + 3, alarms=True, rules={"fall": {"dwell_s": DWELL}})
    confirmed = alarms(run, "confirmed")
    assert len(confirmed) == 1, run.alarms
    anna = next(p for p in run.steps[-1][2] if p["id"] == "anna")
    assert abs(confirmed[0]["x"] - anna["torso"][0]) < 0.6 and abs(confirmed[0]["y"] - anna["torso"][1]) < 0.6
