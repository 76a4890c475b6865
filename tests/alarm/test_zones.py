"""Risky zones with time windows, rest zones with time windows, inactivity and camera offline."""
from datetime import datetime
from zoneinfo import ZoneInfo

import pytest

from services.alarm.engine import AlarmEngine

from .streams import STANDING, LYING, Person, fall, make_site, run, stream

MADRID = ZoneInfo("Europe/Madrid")
DOOR, MID = (4.6, 0.4), (2.5, 1.5)


def at(*args) -> float:
    return datetime(*args, tzinfo=MADRID).timestamp()


def walker(moves, id=1):
    return Person(id, moves[0][1:], [(0.0, STANDING)], moves=moves)


@pytest.fixture
def engine():
    return AlarmEngine(make_site(rules={"camera_offline": {"after_s": 1e9}}, dwell_s=20.0))  # no camera reports here


def test_lingering_at_the_front_door_at_night_raises_a_zone_alert_resolved_on_leaving(engine):
    person = walker([(0.0, *MID), (3.0, *DOOR), (20.0, *DOOR), (23.0, *MID)])
    changes = run(engine, stream([person], until=30.0), t0=at(2026, 12, 13, 23, 30))
    assert [(c.kind, c.state) for c in changes] == [("zone", "confirmed"), ("zone", "resolved")]
    conf = changes[0]
    assert conf.zone == "front-door" and conf.track_id == 1 and "front-door" in conf.reason
    entered = at(2026, 12, 13, 23, 30) + 2.6  # about when the median position crosses into the zone
    assert abs(conf.started - entered) < 1.0 and abs(conf.t - conf.started - 10.0) < 0.2
    assert "left risky zone" in changes[1].reason


@pytest.mark.parametrize("when, stay, expect", [
    ((2026, 12, 13, 12, 0), 20.0, 0),   # daytime: the door is no risk
    ((2026, 12, 13, 23, 30), 5.0, 0),   # at night, a quick check of the lock: shorter than the zone's dwell
    ((2026, 12, 14, 5, 50), 20.0, 1),   # early morning, still inside 23:00-06:00
])
def test_front_door_alerts_only_inside_its_window_and_after_its_dwell(engine, when, stay, expect):
    person = walker([(0.0, *MID), (3.0, *DOOR), (3.0 + stay, *DOOR), (6.0 + stay, *MID)])
    changes = run(engine, stream([person], until=stay + 10.0), t0=at(*when))
    assert sum(1 for c in changes if c.state == "confirmed") == expect


def test_walking_out_of_the_front_door_keeps_the_alert_open(engine):
    person = Person(1, DOOR, [(0.0, STANDING)], moves=[(0.0, *MID), (3.0, *DOOR)], dies=18.0)
    changes = run(engine, stream([person], until=40.0), t0=at(2026, 12, 13, 23, 30))
    assert [c.state for c in changes] == ["confirmed"]
    assert [a.kind for a in engine.open_alarms()] == ["zone"]


def test_a_rest_zone_with_a_window_excuses_lying_only_inside_it():
    site = make_site(zones={"bedroom": [{"id": "bed", "kind": "rest", "min": [1.4, 0.8], "max": [3.4, 2.4], "active": ["21:00", "10:00"]}]},
                     dwell_s=20.0)
    bed = Person(1, (2.4, 1.6), fall(at=2.0, z_to=0.35, takes=3.0))
    assert run(AlarmEngine(site), stream([bed], until=40.0), room="bedroom", t0=at(2026, 12, 13, 3, 0)) == []
    changes = run(AlarmEngine(site), stream([bed], until=40.0), room="bedroom", t0=at(2026, 12, 13, 15, 0))
    assert [c.state for c in changes] == ["suspected", "confirmed"]


# -------------------------------------------------------------- inactivity
def test_nobody_seen_for_four_daytime_hours_raises_inactivity_resolved_when_seen_again(engine):
    seen = at(2026, 12, 14, 9, 0)
    run(engine, stream([Person(1, MID, [(0.0, STANDING)], dies=2.0)], until=3.0), t0=seen)
    assert engine.tick(at(2026, 12, 14, 12, 59)) == []
    [alert] = engine.tick(at(2026, 12, 14, 13, 3))
    assert (alert.kind, alert.state, alert.room) == ("inactivity", "confirmed", "living")
    assert abs(alert.started - (seen + 2.0)) < 0.1
    assert engine.tick(at(2026, 12, 14, 14, 0)) == []  # one alert, not one per tick
    back = run(engine, stream([Person(2, MID, [(0.0, STANDING)])], until=0.2), room="bedroom", t0=at(2026, 12, 14, 14, 0))
    assert [(c.kind, c.state) for c in back] == [("inactivity", "resolved")]
    assert "bedroom" in back[0].reason


def test_a_night_away_counts_only_the_daytime_hours(engine):
    run(engine, stream([Person(1, MID, [(0.0, STANDING)], dies=1.0)], until=2.0), t0=at(2026, 12, 13, 21, 0))
    assert engine.tick(at(2026, 12, 14, 10, 30)) == []  # 1 h last evening + 2.5 h this morning
    assert [c.kind for c in engine.tick(at(2026, 12, 14, 11, 30))] == ["inactivity"]


def test_no_inactivity_alert_before_anybody_was_seen_or_in_a_replay(engine):
    assert engine.tick(at(2026, 12, 14, 20, 0)) == []
    run(engine, stream([Person(1, MID, fall(at=1.0, up_at=3.0))], until=10.0))  # replay time: 1970-01-01, night
    assert [c.kind for c in engine.tick(5 * 3600.0)] == []


def test_a_carer_closing_inactivity_waits_for_somebody_to_be_seen_before_the_next(engine):
    run(engine, stream([Person(1, MID, [(0.0, STANDING)], dies=1.0)], until=2.0), t0=at(2026, 12, 14, 8, 0))
    [alert] = engine.tick(at(2026, 12, 14, 12, 30))
    engine.resolve(alert.alarm_id, at(2026, 12, 14, 12, 31), "ana")
    assert engine.tick(at(2026, 12, 14, 21, 0)) == []


# ----------------------------------------------------------- camera offline
def test_a_camera_offline_too_long_raises_a_technical_alert_resolved_when_back():
    engine = AlarmEngine(make_site(rules={"camera_offline": {"after_s": 120}}))
    t0 = at(2026, 12, 14, 10, 0)
    for room, cam in engine.cameras:
        engine.camera_state(room, cam, t0, "online")
    engine.tick(t0)
    engine.camera_state("living", "cam2", t0 + 10, "offline")
    for t in range(20, 131, 10):
        for room, cam in engine.cameras:
            if (room, cam) != ("living", "cam2"):
                engine.camera_state(room, cam, t0 + t, "online")
        if t < 130:
            assert engine.tick(t0 + t) == []
    engine.camera_state("living", "cam2", t0 + 125, "reconnecting")
    [alert] = engine.tick(t0 + 130)
    assert (alert.kind, alert.state, alert.room, alert.camera) == ("camera_offline", "confirmed", "living", "cam2")
    assert alert.started == t0 + 10 and "reconnecting" in alert.reason
    [back] = engine.camera_state("living", "cam2", t0 + 140, "online")
    assert back.state == "resolved" and back.alarm_id == alert.alarm_id


def test_a_camera_that_stops_reporting_counts_as_offline():
    engine = AlarmEngine(make_site(rules={"camera_offline": {"after_s": 60}}))
    t0 = at(2026, 12, 14, 10, 0)
    engine.expect_camera_reports(t0)  # as the service does at start
    for t in (0, 30, 61):
        engine.camera_state("bedroom", "cam1", t0 + t, "online")
    alerts = engine.tick(t0 + 61)
    assert sorted((c.room, c.camera) for c in alerts) == [("bedroom", "cam2"), ("living", "cam1"), ("living", "cam2"),
                                                          ("living", "cam3"), ("living", "cam4")]
    assert all("no state report" in c.reason for c in alerts)


def test_a_router_outage_is_not_every_camera_going_offline():
    """While the service hears nothing on the bus (deaf: no router), camera silence is not counted;
    it counts again from when the service hears again, and a camera still silent then is offline."""
    engine = AlarmEngine(make_site(rules={"camera_offline": {"after_s": 60}}))
    control = AlarmEngine(make_site(rules={"camera_offline": {"after_s": 60}}))
    t0 = at(2026, 12, 14, 10, 0)
    for e in (engine, control):
        e.expect_camera_reports(t0)
        for room, cams in (("living", ("cam1", "cam2", "cam3", "cam4")), ("bedroom", ("cam1", "cam2"))):
            for cam in cams:
                e.camera_state(room, cam, t0 + 1, "online")
    for t in range(10, 200, 1):  # the router is down from 10 s to 199 s
        engine.deaf(t0 + t)
        assert engine.tick(t0 + t) == []
    assert len(control.tick(t0 + 199)) == 6  # the control: every camera "offline"
    for room, cams in (("living", ("cam1", "cam2", "cam3", "cam4")), ("bedroom", ("cam1",))):  # back: all but one report again
        for cam in cams:
            engine.camera_state(room, cam, t0 + 202, "online")
    assert engine.tick(t0 + 250) == []  # within after_s of hearing again
    late = engine.tick(t0 + 260)
    assert [(c.room, c.camera, c.kind) for c in late] == [("bedroom", "cam2", "camera_offline")]
    assert "no state report from camera cam2 for 61 s" in late[0].reason


def test_without_camera_reports_expected_a_replay_raises_no_camera_alerts():
    engine = AlarmEngine(make_site(rules={"camera_offline": {"after_s": 60}}))
    assert engine.tick(0.0) == [] and engine.tick(600.0) == []
    engine.camera_state("living", "cam1", 610.0, "online")  # once a camera has reported, its silence counts
    assert [(c.camera, c.kind) for c in engine.tick(671.0)] == [("cam1", "camera_offline")]


def test_unknown_camera_states_are_refused_with_the_names():
    engine = AlarmEngine(make_site())
    with pytest.raises(KeyError, match="no camera 'cam9' in room 'living'"):
        engine.camera_state("living", "cam9", 0.0, "online")


def test_restored_camera_and_inactivity_alerts_are_resolved_by_what_resolves_them():
    site = make_site(rules={"camera_offline": {"after_s": 60}})
    first = AlarmEngine(site)
    t0 = at(2026, 12, 14, 10, 0)
    first.expect_camera_reports(t0)
    run(first, stream([Person(1, MID, [(0.0, STANDING)], dies=1.0)], until=2.0), t0=t0)
    alerts = first.tick(t0 + 5 * 3600)
    assert {c.kind for c in alerts} == {"camera_offline", "inactivity"}
    second = AlarmEngine(site)
    second.restore(alerts, next_seq=len(alerts))
    assert [c.state for c in second.camera_state("living", "cam1", t0 + 5 * 3600 + 1, "online")] == ["resolved"]
    back = run(second, stream([Person(3, MID, [(0.0, LYING)])], until=0.1), t0=t0 + 5 * 3600 + 2)
    assert [(c.kind, c.state) for c in back] == [("inactivity", "resolved")]


def test_after_a_start_with_nobody_ever_seen_inactivity_counts_from_the_start(engine):
    """Someone lying still from before a restart is in every camera's first background and is never
    tracked: the service counts inactivity from its start, so 4 daytime hours later somebody is
    told; anybody seen meanwhile makes it the ordinary rule again."""
    start = at(2026, 12, 14, 9, 0)
    engine.watch_from_start(start)
    assert engine.tick(at(2026, 12, 14, 12, 59)) == []
    [alert] = engine.tick(at(2026, 12, 14, 13, 1))
    assert (alert.kind, alert.state, alert.room) == ("inactivity", "confirmed", "living")
    assert "since the system started" in alert.reason and alert.started == start
    back = run(engine, stream([Person(2, MID, [(0.0, STANDING)])], until=0.2), room="bedroom", t0=at(2026, 12, 14, 14, 0))
    assert [(c.kind, c.state) for c in back] == [("inactivity", "resolved")]
    engine.watch_from_start(at(2026, 12, 14, 15, 0))  # somebody was seen: the start is no sighting
    [again] = engine.tick(at(2026, 12, 14, 18, 1))
    assert "last in bedroom" in again.reason


def test_a_restored_zone_alert_of_a_zone_the_site_no_longer_has_does_not_stop_the_rules():
    """The front-door zone was removed from the site file while its alert was open: the restored alert
    stays open (a person closes it), and the room's other tracks are still read (a fall is raised)."""
    from services.alarm.lifecycle import AlarmChange

    site = make_site(zones={"living": []})
    engine = AlarmEngine(site)
    old = AlarmChange(alarm_id="zone-living-20270101T010000Z-5", kind="zone", state="confirmed", room="living", started=0.0,
                      reason="in risky zone front-door for 10 s", track_id=1, x=4.5, y=0.4, z=1.1, zone="front-door", t=0.0)
    engine.restore([old], next_seq=5)
    changes = run(engine, stream([Person(1, (3.0, 1.0), [(0.0, STANDING)]), Person(2, (2.5, 1.5), fall(at=5.0))], until=12.0), t0=100.0)
    assert [(c.kind, c.state) for c in changes] == [("fall", "suspected")]
    assert [a.alarm_id for a in engine.open_alarms() if a.kind == "zone"] == [old.alarm_id]
