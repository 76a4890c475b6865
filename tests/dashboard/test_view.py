"""The dashboard's pure core: trails, heights, what a client is sent, alarms and health."""
import pytest

from alarm.streams import make_site
from services.common.schema import AlarmEvent, Track
from services.dashboard.view import AlarmsView, HealthView, RoomView, Seen, SiteView, alarm_from_event


def walk(room: RoomView, t0: float, t1: float, hz: float = 15.0, track_id: int = 1, z: float = 1.1, lost_at_end=False):
    n = int(round((t1 - t0) * hz))
    for i in range(n):
        t = t0 + i / hz
        room.observe(t, [Track(track_id, 1.0 + 0.5 * (t - t0), 2.0, z, colour="#aa3300")])
    if lost_at_end:
        room.observe(t1, [], [Track(track_id, 1.0, 2.0, z)])


def test_a_walking_person_is_sampled_at_most_once_per_sample_interval_over_the_height_window():
    room = RoomView("living", sample_s=0.2, height_s=10.0)
    walk(room, 100.0, 130.0)  # 30 s at 15 Hz
    [p] = room.people.values()
    ts = [s[1] for s in p.samples]
    gaps = [b - a for a, b in zip(ts, ts[1:])]
    assert min(gaps) >= 0.2 - 1e-9
    assert ts[0] >= 130.0 - 1 / 15 - 10.0  # older than the window: dropped
    assert 10.0 / 0.27 - 2 <= len(ts) <= 10.0 / 0.2 + 1
    assert p.colour == "#aa3300" and p.live


def test_a_new_client_gets_everything_kept_then_only_the_samples_it_has_not_seen():
    view = SiteView(make_site())
    walk(view.rooms["living"], 0.0, 3.0)
    seen = Seen()
    first = {name: data for name, data in view.changes(seen, now=3.0) if name == "room" and data["room"] == "living"}["room"]
    assert first["full"] and first["ids"] == [1]
    pts = first["people"][0]["points"]
    assert len(pts) >= 10 and all(len(p) == 4 for p in pts)
    assert view.changes(seen, now=3.05) == []  # nothing new, health sent less than a second ago
    walk(view.rooms["living"], 3.0, 4.0)
    [(name, upd)] = view.changes(seen, now=4.0 - 0.5)
    assert name == "room" and not upd["full"]
    new = upd["people"][0]["points"]
    assert new and new[0][0] > pts[-1][0]  # only what came after
    assert {"bedroom"}.isdisjoint({d["room"] for n, d in view.changes(seen, now=3.6) if n == "room"})


def test_a_track_the_tracker_stops_reporting_is_shown_lost_then_forgotten():
    room = RoomView("living", gone_keep_s=5.0)
    walk(room, 0.0, 2.0, track_id=4)
    room.observe(2.0, [Track(5, 3.0, 3.0, 1.0)])  # 4 is no longer reported
    assert not room.people[4].live and room.people[5].live
    v = room.version
    ev = room.since(v - 1, now=2.0)
    assert 4 in ev["ids"]
    room.observe(7.5, [Track(5, 3.0, 3.0, 1.0)])
    assert 4 not in room.people
    assert room.since(v, now=7.5)["ids"] == [5]


def test_a_track_reported_lost_is_shown_lost_at_once():
    room = RoomView("living")
    walk(room, 0.0, 1.0, track_id=2, lost_at_end=True)
    assert not room.people[2].live and room.people[2].gone_t == 1.0


def test_an_iteration_far_in_the_past_does_not_move_anybody():
    room = RoomView("living")
    walk(room, 100.0, 101.0)
    before = list(room.people[1].samples)
    room.observe(50.0, [Track(1, 4.0, 3.0, 0.1)])
    assert list(room.people[1].samples) == before


def test_a_colour_that_is_not_rrggbb_is_drawn_grey():
    room = RoomView("living")
    room.observe(1.0, [Track(1, 1.0, 1.0, 1.0, colour='"><script>')])
    assert room.people[1].colour == "#808080"


@pytest.mark.parametrize("kw", [{"sample_s": 0.0}, {"height_s": -1.0}, {"gone_keep_s": -1.0}])
def test_room_view_parameters_are_checked(kw):
    with pytest.raises(ValueError, match="must be"):
        RoomView("living", **kw)


def event(state: str, t: float, alarm_id: str = "fall-living-1", started: float = 10.0) -> dict:
    return alarm_from_event(AlarmEvent(alarm_id=alarm_id, room="living", kind="fall", state=state, reason=state,
                                       x=1.0, y=2.0, z=0.2, started_ns=int(started * 1e9), t_ns=int(t * 1e9)))


def test_alarms_hold_each_alarms_latest_state_newest_first_and_ignore_an_older_change():
    view = AlarmsView()
    assert view.update(event("suspected", 11.0))
    assert view.update(event("confirmed", 70.0))
    assert not view.update(event("suspected", 11.0))  # a late or re-published older change
    assert view.update(event("suspected", 200.0, alarm_id="fall-living-2", started=199.0))
    assert [(a["alarm_id"], a["state"]) for a in view.listing()] == [("fall-living-2", "suspected"), ("fall-living-1", "confirmed")]


def test_alarms_forget_closed_ones_first_beyond_their_limit():
    view = AlarmsView(keep=2)
    view.update(event("suspected", 1.0, "a", started=1.0))
    view.update(event("resolved", 2.0, "b", started=0.5))
    view.update(event("confirmed", 3.0, "c", started=3.0))
    assert sorted(view.alarms) == ["a", "c"]


def test_alarms_seeded_from_the_history_keep_who_acknowledged():
    view = AlarmsView()
    view.update({**event("acknowledged", 80.0), "by": "ana"})
    view.update(event("acknowledged", 80.0))  # the same change, re-published at start without 'by'
    assert view.listing()[0]["by"] == "ana"


HEALTH_CASES = [
    # (what happens, then now, expected health of tracker/living)
    ([], 100.0, "missing"),
    ([("alive", True, 99.0)], 100.0, "starting"),
    ([("status", True, 99.0)], 100.0, "ok"),
    ([("status", False, 99.0)], 100.0, "not-ready"),
    ([("status", True, 80.0)], 100.0, "silent"),
    ([("status", True, 99.0), ("alive", False, 99.5)], 100.0, "down"),
    ([("status", True, 99.0), ("alive", False, 99.5), ("alive", True, 99.7), ("status", True, 99.8)], 100.0, "ok"),
]


@pytest.mark.parametrize("happenings, now, expected", HEALTH_CASES)
def test_a_services_health_from_its_status_messages_and_liveliness(happenings, now, expected):
    health = HealthView(make_site(), stale_s=10.0)
    for what, value, t in happenings:
        if what == "status":
            health.status("tracker", "living", value, [] if value else ["bus: no router"], t)
        else:
            health.liveliness("tracker", "living", value, t)
    [row] = [s for s in health.snapshot(now)["services"] if (s["service"], s["instance"]) == ("tracker", "living")]
    assert row["health"] == expected and row["expected"]


def test_every_service_and_camera_of_the_site_is_listed_before_it_reports():
    snap = HealthView(make_site()).snapshot(0.0)
    names = {f"{s['service']}/{s['instance']}" for s in snap["services"]}
    assert {"alarm/main", "notify/main", "tracker/living", "tracker/bedroom", "capture/living.cam1", "capture/bedroom.cam2"} <= names
    assert len(snap["cameras"]) == 6 and {c["health"] for c in snap["cameras"]} == {"unknown"}


def test_camera_states_show_online_offline_and_silence():
    health = HealthView(make_site(), stale_s=10.0)
    assert health.camera("living", "cam2", "offline", "no frames for 5 s", 0.0, 5.0, 3, t=100.0)
    assert not health.camera("living", "cam9", "online", "", 15.0, 0.0, 0, t=100.0)
    health.camera("living", "cam1", "online", "", 14.8, 0.07, 0, t=100.0)
    cams = {c["camera"]: c for c in health.snapshot(101.0)["cameras"] if c["room"] == "living"}
    assert cams["cam1"]["health"] == "online" and cams["cam1"]["fps"] == 14.8
    assert cams["cam2"]["health"] == "offline" and cams["cam2"]["reason"] == "no frames for 5 s" and cams["cam2"]["reconnects"] == 3
    assert {c["camera"]: c["health"] for c in health.snapshot(111.0)["cameras"] if c["room"] == "living"}["cam1"] == "silent"


def test_health_goes_out_again_each_second_so_ages_stay_current():
    view = SiteView(make_site(), health_period_s=1.0)
    seen = Seen()
    assert "health" in [n for n, _ in view.changes(seen, 10.0)]
    assert "health" not in [n for n, _ in view.changes(seen, 10.5)]
    assert "health" in [n for n, _ in view.changes(seen, 11.0)]


def test_made_up_service_names_cannot_grow_the_health_table_without_bound():
    health = HealthView(make_site())
    for i in range(2000):
        health.status("junk", f"i{i}", True, [], 1.0)
    assert len(health.services) <= 501


def test_one_tracks_message_stamped_years_ahead_does_not_freeze_the_room():
    """A tracker whose clock was wrong for one message (or that restarted after an NTP step back) stamped
    it in 2199: the room's next iterations, on the right clock, still move its people (the hub puts every
    tracker's times on its own clock, as the alarm service does)."""
    from services.common import keys
    from services.common.schema import Tracks
    from services.dashboard.hub import Dashboard

    now = {"t": 1_800_000_000.0}
    dash = Dashboard(make_site(), bus=None, clock=lambda: now["t"])
    key = keys.tracks(dash.site.site, "living")

    def send(t, x, z):
        dash.on_tracks(key, Tracks(room="living", iteration=1, tracks=[Track(1, x, 2.0, z).to_dict()], lost=[], t_ns=int(t * 1e9)))

    send(now["t"], 1.0, 1.1)
    now["t"] += 1.0
    send(7.2e9, 2.0, 1.1)  # 2198
    for k in range(20):
        now["t"] += 0.5
        send(now["t"], 3.0, 0.2)  # on the floor
    samples = dash.view.rooms["living"].people[1].samples
    assert samples[-1][2:] == (3.0, 2.0, 0.2) and samples[-1][1] == pytest.approx(now["t"])


def test_a_status_is_shown_only_for_the_service_whose_key_it_came_on():
    """The router lets each service put its own status only; a status body naming another service (a
    taken-over capture saying 'alarm/main ready') is dropped and counted."""
    from services.common import keys
    from services.common.messages import ServiceStatus
    from services.dashboard.hub import Dashboard

    dash = Dashboard(make_site(), bus=None, clock=lambda: 1_800_000_000.0)
    forged = ServiceStatus(service="alarm", instance="main", ready=True, reasons=[])
    dash._on_status(keys.status(dash.site.site, "capture", "living-cam1"), forged)
    assert dash.skipped["status: not on its own service's key"] == 1
    alarm = lambda: next(s for s in dash.view.health.snapshot(1_800_000_000.0)["services"] if s["service"] == "alarm")  # noqa: E731
    assert alarm()["ready"] is None
    dash._on_status(keys.status(dash.site.site, "alarm", "main"), forged)
    assert dash.skipped["status: not on its own service's key"] == 1
    assert alarm()["ready"] is True
