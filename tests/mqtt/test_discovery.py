"""Discovery configs against Home Assistant's documented schemas, and the pure core (no broker)."""
import copy
import json

import pytest

from alarm.streams import EXAMPLE, example_dict
from services.common.config import ConfigError, site_from_dict
from services.common.schema import Track
from services.mqtt.discovery import availability_topics, discovery_messages
from services.mqtt.home import HomeState

from .hass import check

T0 = 1_800_000_000.0


def make_site(**mqtt):
    data = example_dict()
    data["mqtt"] = {"enabled": True, **mqtt}
    return site_from_dict(data, "test-site")


def by_id(messages):
    return {p["unique_id"].removeprefix("eldercare_grandma-flat_"): (t, p) for t, p in messages}


def test_every_discovery_config_passes_home_assistants_documented_schema():
    site = make_site()
    messages = discovery_messages(site, site.mqtt)
    assert messages
    problems = [p for topic, payload in messages for p in check(topic, payload)]
    assert problems == []
    ids = by_id(messages)
    expected = {f"{r}_{e}" for r in ("living", "bedroom") for e in ("fall", "people", "alarm", "alarm_since", "watching", "ack")}
    expected |= {f"living_cam{i}_connectivity" for i in (1, 2, 3, 4)} | {f"bedroom_cam{i}_connectivity" for i in (1, 2)}
    expected |= {"site_inactivity", "site_notify"}
    assert set(ids) == expected
    assert len({p["unique_id"] for _, p in messages}) == len(messages)
    topic, fall = ids["living_fall"]
    assert topic == "homeassistant/binary_sensor/eldercare_grandma-flat/living_fall/config"
    assert fall["device_class"] == "safety" and fall["device"]["name"] == "Living room"
    assert ids["living_alarm"][1]["options"] == ["none", "suspected", "confirmed", "acknowledged"]
    assert ids["living_watching"][1]["device_class"] == "problem"
    assert ids["bedroom_cam1_connectivity"][1]["device_class"] == "connectivity"
    assert ids["living_ack"][1]["command_topic"] == "eldercare/grandma-flat/room/living/ack"
    # one device per room, one for the site, the rooms via the site
    devices = {json.dumps(p["device"], sort_keys=True) for _, p in messages}
    assert len(devices) == 3
    assert {p["device"].get("via_device") for _, p in messages} == {"eldercare_grandma-flat", None}
    # the availability topics named are the bridge's and the services' the bridge publishes
    named = {a["topic"] for _, p in messages for a in p["availability"]}
    assert named == {"eldercare/grandma-flat/bridge/availability", *availability_topics(site, site.mqtt)}


@pytest.mark.parametrize("break_it, says", [
    (lambda p: p.update(device_clas="safety"), "unknown option 'device_clas'"),
    (lambda p: p.update(device_class="fall"), "not a binary_sensor device class"),
    (lambda p: p.pop("state_topic"), "state_topic is required"),
    (lambda p: p["device"].pop("identifiers"), "device needs identifiers or connections"),
    (lambda p: p.update(availability_topic="x/y"), "must not be used together"),
    (lambda p: p["origin"].pop("name"), "origin needs a name"),
    (lambda p: p.update(state_topic="a/#/b"), "'#' must be a whole last level"),
    (lambda p: p.update(qos=3), "qos must be"),
    (lambda p: p.update(name="Living room fall"), "must not repeat the device name"),
])
def test_the_validator_rejects_what_home_assistant_would(break_it, says):
    site = make_site()
    topic, payload = by_id(discovery_messages(site, site.mqtt))["living_fall"]
    payload = copy.deepcopy(payload)
    break_it(payload)
    assert any(says in p for p in check(topic, payload)), check(topic, payload)


def test_the_validator_knows_the_sensor_and_button_rules():
    site = make_site()
    ids = by_id(discovery_messages(site, site.mqtt))
    topic, alarm = ids["living_alarm"]
    assert any("needs a non-empty options list" in p for p in check(topic, {**alarm, "options": []}))
    assert any("no state_class" in p for p in check(topic, {**alarm, "state_class": "measurement"}))
    topic, since = ids["living_alarm_since"]
    assert any("no state_class" in p for p in check(topic, {**since, "unit_of_measurement": "s"}))
    topic, button = ids["living_ack"]
    assert any("has no wildcards" in p for p in check(topic, {**button, "command_topic": "a/+/ack"}))
    assert any("entity_category" in p for p in check(*ids["living_watching"][:1], {**ids["living_watching"][1], "entity_category": "config"}))
    assert check("homeassistant/binary_sensor/bad id/x/config", alarm)


def test_people_positions_are_discovered_only_when_the_installer_turns_them_on():
    site = make_site()
    people = by_id(discovery_messages(site, site.mqtt))["living_people"][1]
    assert "json_attributes_topic" not in people
    site = make_site(publish_positions=True)
    ids = by_id(discovery_messages(site, site.mqtt))
    assert ids["living_people"][1]["json_attributes_topic"] == "eldercare/grandma-flat/room/living/people/positions"
    assert check(*ids["living_people"]) == []


def test_entity_ids_that_would_collide_are_refused_with_both_names():
    data = example_dict()
    data["rooms"][0]["id"] = "a_b"
    data["rooms"][0]["cameras"][0]["id"] = "c"
    data["rooms"][1]["id"] = "a"
    data["rooms"][1]["cameras"][0]["id"] = "b_c"
    site = site_from_dict(data, "t")
    with pytest.raises(ValueError, match=r"rooms\.a\.cameras\.b_c and rooms\.a_b\.cameras\.c .*'a_b_c_connectivity'"):
        discovery_messages(site, site.mqtt)


def test_the_mqtt_section_is_off_by_default_and_bad_values_are_named_by_their_path():
    assert site_from_dict(example_dict(), "t").mqtt.enabled is False
    for bad, where in (({"topic_prefix": "eldercare/#"}, "mqtt.topic_prefix"), ({"ca_file": "ca.pem"}, "mqtt"),
                       ({"password": "hunter2"}, "mqtt.password: unknown key"), ({"port": 0}, "mqtt.port")):
        data = example_dict()
        data["mqtt"] = bad
        with pytest.raises(ConfigError) as err:
            site_from_dict(data, "t")
        assert any(e.startswith(where) for e in err.value.errors), err.value.errors
    assert make_site(tls=True).mqtt.broker_port == 8883 and make_site().mqtt.broker_port == 1883


# --------------------------------------------------------------- the core
def alarm(state, t, kind="fall", room="living", alarm_id="fall-living-1", x=2.5):
    return {"alarm_id": alarm_id, "kind": kind, "room": room, "state": state, "reason": f"{state} by the rules",
            "t": t, "started": T0, "track_id": 3, "x": x, "y": 1.5, "z": 0.2, "zone": None, "camera": None}


def watched(home, now, rooms=("living", "bedroom")):
    """Every service and camera of the rooms reporting fine."""
    home.alive("alarm", "main", True)
    for r in rooms:
        home.alive("tracker", r, True)
        home.status("tracker", r, True, [], {}, now)
        home.observe(r, now, [])
        for cam in home.site.room(r).cameras:
            home.camera(r, cam.id, "online", "", now)


def test_a_fall_turns_the_sensor_on_and_the_state_goes_suspected_confirmed_acknowledged_none():
    site = make_site()
    home = HomeState(site, site.mqtt, started=T0)
    s = home.states(T0)
    assert s["eldercare/grandma-flat/room/living/fall"] == "OFF"
    assert s["eldercare/grandma-flat/room/living/alarm"] == "none"
    assert s["eldercare/grandma-flat/room/living/alarm/since"] == "None"
    seen = []
    for i, state in enumerate(("suspected", "confirmed", "acknowledged", "resolved")):
        home.alarm(alarm(state, T0 + i))
        s = home.states(T0 + i)
        seen.append((s["eldercare/grandma-flat/room/living/fall"], s["eldercare/grandma-flat/room/living/alarm"]))
        if state != "resolved":
            assert s["eldercare/grandma-flat/room/living/alarm/since"] == "2027-01-15T08:00:00+00:00"
            attrs = json.loads(s["eldercare/grandma-flat/room/living/alarm/attributes"])
            assert attrs["alarm_id"] == "fall-living-1" and attrs["alarm_state"] == state
            assert not {"x", "y", "z", "track_id"} & set(attrs)
        assert s["eldercare/grandma-flat/room/bedroom/fall"] == "OFF"
    assert seen == [("ON", "suspected"), ("ON", "confirmed"), ("ON", "acknowledged"), ("OFF", "none")]
    home.alarm(alarm("suspected", T0 + 0.5))  # an older change arriving late changes nothing
    assert home.states(T0 + 5)["eldercare/grandma-flat/room/living/alarm"] == "none"


def test_the_button_acknowledges_only_confirmed_alarms_nobody_answered_and_the_state_shows_the_most_urgent():
    """Not a suspected one: acknowledged, it would never be confirmed, and nobody would be told (any
    client of the broker can press; Home Assistant does not say who)."""
    site = make_site()
    home = HomeState(site, site.mqtt, started=T0)
    home.alarm(alarm("acknowledged", T0 + 1, alarm_id="fall-living-1"))
    home.alarm(alarm("suspected", T0 + 2, kind="zone", alarm_id="zone-living-2"))
    home.alarm(alarm("confirmed", T0 + 3, kind="camera_offline", alarm_id="cam-living-3"))
    home.alarm(alarm("confirmed", T0 + 3, kind="inactivity", room="bedroom", alarm_id="inactivity-bedroom-4"))
    assert home.to_acknowledge("living") == []
    assert home.states(T0 + 4)["eldercare/grandma-flat/room/living/alarm"] == "suspected"
    home.alarm(alarm("confirmed", T0 + 3.5, alarm_id="fall-living-5"))
    assert home.to_acknowledge("living") == ["fall-living-5"]
    assert home.to_acknowledge("bedroom") == ["inactivity-bedroom-4"]
    s = home.states(T0 + 4)
    assert s["eldercare/grandma-flat/room/living/alarm"] == "confirmed"
    assert s["eldercare/grandma-flat/room/bedroom/alarm"] == "confirmed"
    assert s["eldercare/grandma-flat/site/inactivity"] == "ON"
    assert json.loads(s["eldercare/grandma-flat/site/inactivity/attributes"])["rooms"] == ["bedroom"]


def test_a_room_is_watched_only_while_its_tracker_cameras_and_the_alarm_service_report():
    site = make_site(stale_s=10.0)
    home = HomeState(site, site.mqtt, started=T0)
    watching = "eldercare/grandma-flat/room/living/watching"
    assert home.states(T0 + 1)[watching] == "OFF"  # just started: nothing is late yet
    assert home.states(T0 + 11)[watching] == "ON"  # nothing reported within stale_s
    watched(home, T0 + 11)
    s = home.states(T0 + 12)
    assert s[watching] == "OFF" and json.loads(s[watching + "/attributes"]) == {"problems": []}
    assert s["eldercare/grandma-flat/service/tracker/living/availability"] == "online"
    home.camera("living", "cam2", "offline", "rtsp: connection refused", T0 + 12)
    s = home.states(T0 + 13)
    assert s[watching] == "ON" and s["eldercare/grandma-flat/room/living/camera/cam2/connectivity"] == "OFF"
    assert json.loads(s[watching + "/attributes"])["problems"] == ["camera cam2: offline (rtsp: connection refused)"]
    assert s["eldercare/grandma-flat/room/bedroom/watching"] == "OFF"
    home.camera("living", "cam2", "online", "", T0 + 13)
    home.alive("tracker", "living", False)
    s = home.states(T0 + 14)
    assert json.loads(s[watching + "/attributes"])["problems"] == ["tracker living: not running"]
    assert s["eldercare/grandma-flat/service/tracker/living/availability"] == "offline"
    assert s["eldercare/grandma-flat/room/living/people"] == "0"
    s = home.states(T0 + 30)  # everything silent for 19 s
    problems = json.loads(s["eldercare/grandma-flat/room/bedroom/watching/attributes"])["problems"]
    assert "tracker bedroom: no tracks for 19 s" in problems and "camera cam1: silent for 19 s" in problems
    assert s["eldercare/grandma-flat/room/bedroom/people"] == "None"
    home.status("alarm", "main", False, ["store: disk full"], {}, T0 + 30)
    assert "the alarm service is not ready (store: disk full)" in json.loads(home.states(T0 + 30)[watching + "/attributes"])["problems"]
    home.alive("alarm", "main", False)
    assert "the alarm service is not running" in json.loads(home.states(T0 + 30)[watching + "/attributes"])["problems"]
    assert "the bridge itself: bus: down" in json.loads(home.states(T0 + 30, "bus: down")[watching + "/attributes"])["problems"]


def test_people_are_a_count_and_positions_come_out_only_when_turned_on():
    tracks = [Track(1, 2.51, 1.49, 1.1), Track(2, 0.7, 3.2, 0.4)]
    site = make_site()
    home = HomeState(site, site.mqtt, started=T0)
    home.observe("living", T0, tracks)
    s = home.states(T0)
    assert s["eldercare/grandma-flat/room/living/people"] == "2"
    assert not any("positions" in topic for topic in s)
    assert not any(token in payload for payload in s.values() for token in ('"x"', "2.51", "1.49", "3.2"))
    site = make_site(publish_positions=True)
    home = HomeState(site, site.mqtt, started=T0)
    home.observe("living", T0, tracks)
    positions = json.loads(home.states(T0)["eldercare/grandma-flat/room/living/people/positions"])
    assert positions == {"people": [{"id": 1, "x": 2.51, "y": 1.49, "z": 1.1}, {"id": 2, "x": 0.7, "y": 3.2, "z": 0.4}]}
    home.observe("living", T0 + 0.5, [Track(1, 3.0, 1.0, 1.1), Track(2, 0.7, 3.2, 0.4)])  # at most one a second
    assert json.loads(home.states(T0 + 0.5)["eldercare/grandma-flat/room/living/people/positions"]) == positions


def test_notify_s_last_delivery_is_the_attempt_counter_that_grew():
    site = make_site()
    home = HomeState(site, site.mqtt, started=T0)
    status = lambda attempts, t: home.status("notify", "main", True, [], {"notify": {"attempts": attempts}}, t)  # noqa: E731
    status({"sms/sent": 3}, T0)  # what it did before the bridge started is not "the last" one
    assert home.states(T0)["eldercare/grandma-flat/site/notify"] == "none"
    status({"sms/sent": 3, "call/failed": 1}, T0 + 2)
    s = home.states(T0 + 2)
    assert s["eldercare/grandma-flat/site/notify"] == "failed"
    assert json.loads(s["eldercare/grandma-flat/site/notify/attributes"]) == {"channel": "call", "at": "2027-01-15T08:00:02+00:00"}
    status({"sms/sent": 4, "call/failed": 1}, T0 + 4)
    assert home.states(T0 + 4)["eldercare/grandma-flat/site/notify"] == "sent"


def test_the_command_refuses_a_site_whose_bridge_is_off(capsys):
    from services.cli import main
    assert main(["mqtt", "--site", str(EXAMPLE)]) == 2
    err = capsys.readouterr().err
    assert "mqtt.enabled is false" in err and "docs/HOME_ASSISTANT.md" in err
