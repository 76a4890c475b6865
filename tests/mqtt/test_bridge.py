"""The bridge between a real Zenoh router, the real alarm service and a real Mosquitto broker.

The test's own MQTT client plays Home Assistant: it reads the retained discovery configs and
states, and presses the Acknowledge button by publishing on its command topic, as HA does.
"""
import json
import time

import httpx

from alarm.conftest import Events, Feeder
from alarm.streams import LYING, Person, fall
from helpers.inproc import ServerThread, wait_until
from services.alarm.service import AlarmService
from services.common import keys
from services.common.config import load_site
from services.common.messages import ServiceStatus
from services.common.schema import AlarmEvent, CameraState, Masks
from services.mqtt.service import MqttBridge

from .broker import Listener, Mosquitto
from .hass import attributes_problems, check

BASE = "eldercare/grandma-flat"
ROOM = f"{BASE}/room/living"


class Peer:
    """The rest of the box on the bus: the living room's tracker and cameras reporting, as they do."""

    def __init__(self, router):
        self.bus = router.owners()  # each key and token as the service that owns it
        self.bus.liveliness_token(keys.alive("grandma-flat", "tracker", "living"))
        for cam in ("cam1", "cam2", "cam3", "cam4"):
            self.bus.liveliness_token(keys.alive("grandma-flat", "capture", f"living.{cam}"))

    def report(self, cameras=("cam1", "cam2", "cam3", "cam4")):
        self.bus.publish(keys.status("grandma-flat", "tracker", "living"),
                         ServiceStatus(service="tracker", instance="living", ready=True, src="tracker/living"))
        for cam in cameras:
            self.bus.publish(keys.camera_state("grandma-flat", "living", cam),
                             CameraState(room="living", camera=cam, state="online", fps=15.0, src=f"capture/living.{cam}"))

    def close(self):
        self.bus.close()


def bridge_ready(srv) -> bool:
    return srv.get("/readyz").status_code == 200


def discovered(ha: Listener) -> dict[str, dict]:
    return {t: json.loads(ha.get(t)) for t in ha.topics("homeassistant/") if t.endswith("/config") and ha.get(t)}  # empty: removed


def test_a_fall_is_seen_in_home_assistant_and_its_acknowledge_button_acknowledges_it(write_site, router, ha, secrets_env):
    dwell = 4.0
    site_file = write_site()
    site = load_site(site_file)
    site.rules.fall.dwell_s = dwell
    peer = Peer(router)
    events = Events(peer.bus, "grandma-flat")
    alarm, bridge = AlarmService(site), MqttBridge(site)
    # a press the broker kept (retained) is handed to the bridge at each (re)connect: no press
    ha.publish(f"{ROOM}/ack", "PRESS", retain=True)
    with ServerThread(alarm) as asrv, ServerThread(bridge) as bsrv:
        wait_until(lambda: bridge_ready(bsrv), timeout=20)
        time.sleep(0.5)
        assert bridge.presses == 0
        ha.publish(f"{ROOM}/ack", "", retain=True)  # an empty retained message deletes it
        # discovery: every config retained and accepted by Home Assistant's documented schema
        wait_until(lambda: len(discovered(ha)) == len(bridge.discovery))
        configs = discovered(ha)
        assert [p for t, c in configs.items() for p in check(t, c)] == []
        late = Listener(ha.port)  # Home Assistant starting later gets them all, retained
        try:
            wait_until(lambda: discovered(late) == configs and late.get(f"{ROOM}/alarm") is not None, timeout=5)
            assert all(late.retained[t] for t in configs)
        finally:
            late.close()
        # the room's state is retained too; a state published while a client is subscribed reaches it unflagged
        # (MQTT flags only what the broker hands a new subscription), so ask one that comes after it
        later = Listener(ha.port)
        try:
            wait_until(lambda: later.get(f"{ROOM}/alarm") is not None, timeout=5)
            assert later.retained[f"{ROOM}/alarm"]
        finally:
            later.close()
        assert ha.get(f"{BASE}/bridge/availability") == "online"
        wait_until(lambda: ha.get(f"{BASE}/service/alarm/main/availability") == "online")
        assert ha.get(f"{ROOM}/fall") == "OFF" and ha.get(f"{ROOM}/alarm") == "none"
        # the living room's tracker and cameras report: it is watched; the bedroom's do not: it is not
        feeding = Feeder(peer.bus, [Person(7, (2.5, 1.5), fall(at=1.0, z_to=LYING))], until=dwell + 30.0)
        peer.report()
        wait_until(lambda: all(ha.get(f"{ROOM}/camera/cam{i}/connectivity") == "ON" for i in (1, 2, 3, 4)), timeout=10)
        wait_until(lambda: ha.get(f"{BASE}/service/tracker/living/availability") == "online")
        assert ha.get(f"{ROOM}/watching") == "OFF" and ha.json(f"{ROOM}/watching/attributes") == {"problems": []}
        assert ha.get(f"{BASE}/room/bedroom/camera/cam1/connectivity") == "OFF"
        # a fall: the sensor turns on, the state goes suspected, then confirmed after the dwell
        wait_until(lambda: ha.get(f"{ROOM}/alarm") == "suspected", timeout=10)
        [sus] = wait_until(lambda: events.of("suspected"), timeout=5)  # the test's own listener may hear it a moment after the bridge
        assert sus.x is not None and sus.y is not None  # the bus event carries where she is; MQTT must not
        assert ha.get(f"{ROOM}/fall") == "ON"
        assert ha.get(f"{ROOM}/people") == "1"
        # a press while it is only suspected acknowledges nothing: it goes on to be confirmed (nobody told yet,
        # and any client of the broker can press)
        ha.publish(f"{ROOM}/ack", "PRESS")
        wait_until(lambda: "nothing to acknowledge" in (ha.json(f"{ROOM}/ack/result") or {}).get("result", ""), timeout=10)
        wait_until(lambda: ha.get(f"{ROOM}/alarm") == "confirmed", timeout=dwell + 10)
        states = [p.decode() for t, p in ha.all if t == f"{ROOM}/alarm"]
        assert states[-3:] == ["none", "suspected", "confirmed"] or states[-2:] == ["suspected", "confirmed"], states
        attrs = ha.json(f"{ROOM}/alarm/attributes")
        assert attrs["alarm_id"] == sus.alarm_id and attrs["kind"] == "fall" and attrs["alarm_state"] == "confirmed"
        assert ha.get(f"{ROOM}/alarm/since") == attrs["started"]
        # Home Assistant presses Acknowledge: the alarm service acknowledges it, with an audit entry
        ha.publish(f"{ROOM}/ack", "PRESS")
        wait_until(lambda: ha.get(f"{ROOM}/alarm") == "acknowledged", timeout=10)
        history = httpx.get(f"{asrv.url}/alarms/{sus.alarm_id}").json()["history"]
        assert [(h["state"], h["by"]) for h in history] == [("suspected", None), ("confirmed", None), ("acknowledged", "home-assistant")]
        result = ha.json(f"{ROOM}/ack/result")
        assert result["result"] == "acknowledged" and result["acknowledged"] == [sus.alarm_id]
        assert ha.get(f"{ROOM}/fall") == "ON"  # acknowledged is still open: she is still on the floor
        # every attributes topic a config names holds a JSON object Home Assistant keeps whole
        named = {c["json_attributes_topic"] for c in configs.values() if "json_attributes_topic" in c}
        assert named and [p for t in named if ha.get(t) is not None for p in attributes_problems(t, ha.get(t))] == []
        # a second press: nothing is waiting for an answer any more
        ha.publish(f"{ROOM}/ack", "PRESS")
        wait_until(lambda: "nothing to acknowledge" in ha.json(f"{ROOM}/ack/result")["result"], timeout=10)
        # privacy: people as a count; no position, no image, no mask anywhere on the broker
        peer.bus.publish(keys.masks("grandma-flat", "living", "cam1"), Masks(room="living", camera="cam1", width=16, height=16))
        time.sleep(0.5)
        feeding.close()
    peer.close()
    assert_private(ha.all)
    assert [p for t, p in ha.all if t == f"{ROOM}/people"] and not [t for t, _ in ha.all if "positions" in t]


def assert_private(messages):
    """Every payload is short text; none holds coordinates, an image or a mask."""
    assert messages
    for topic, payload in messages:
        assert not any(w in topic.lower() for w in ("mask", "image", "frame", "camera_image", "position")), topic
        text = payload.decode("utf-8")  # raises on binary (a mask or an image would be)
        assert len(payload) < 4000, (topic, len(payload))
        assert not text.startswith(("\x89PNG", "\xff\xd8", "ECM")), topic
        if text.startswith("{"):
            def walk(obj, path=""):
                if isinstance(obj, dict):
                    for k, v in obj.items():
                        assert k not in ("x", "y", "z", "track_id", "position", "positions", "motion", "colour"), (topic, path + k)
                        walk(v, f"{path}{k}.")
                elif isinstance(obj, list):
                    for v in obj:
                        walk(v, path)
            walk(json.loads(text))


def test_the_broker_restarted_mid_scene_gets_discovery_and_state_back_within_5_s(write_site, router, mosquitto, ha, secrets_env):
    site = load_site(write_site())
    peer = Peer(router)
    alarm, bridge = AlarmService(site), MqttBridge(site)

    def event(state, t):
        return AlarmEvent(alarm_id="fall-living-test-1", room="living", kind="fall", state=state, reason=f"test: {state}",
                          x=2.5, y=1.5, z=0.2, started_ns=int((t - 5) * 1e9), t_ns=int(t * 1e9), src="alarm/main")

    with ServerThread(alarm), ServerThread(bridge) as bsrv:
        wait_until(lambda: bridge_ready(bsrv), timeout=20)
        sent = time.monotonic()
        peer.bus.publish(keys.alarm("grandma-flat", "living", "fall-living-test-1"), event("suspected", time.time()))
        wait_until(lambda: ha.get(f"{ROOM}/alarm") == "suspected", timeout=5, interval=0.005)
        print(f"bus -> Home Assistant's client: {1000 * (time.monotonic() - sent):.0f} ms")
        mosquitto.stop()
        wait_until(lambda: not bridge.broker.connected.is_set(), timeout=10)
        assert not bridge_ready(bsrv)
        assert any("mqtt: lost the broker" in r for r in bsrv.get("/readyz").json()["reasons"])
        # the scene goes on while the broker is away
        peer.bus.publish(keys.alarm("grandma-flat", "living", "fall-living-test-1"), event("confirmed", time.time()))
        time.sleep(1.0)
        ha.forget()
        mosquitto.start()  # no persistence: every retained message is gone
        back = time.monotonic()
        wait_until(lambda: ha.get(f"{ROOM}/alarm") == "confirmed" and len(discovered(ha)) == len(bridge.discovery), timeout=5)
        took = time.monotonic() - back
        assert ha.get(f"{ROOM}/fall") == "ON" and ha.get(f"{BASE}/bridge/availability") == "online"
        print(f"state back {took:.2f} s after the broker restarted")
        wait_until(lambda: bridge_ready(bsrv), timeout=5)
        # Home Assistant restarts (its birth message): discovery and state are sent again
        before = sum(1 for t, _ in ha.all if t.startswith("homeassistant/"))
        resyncs = bridge.resyncs
        ha.publish("homeassistant/status", "online")
        wait_until(lambda: sum(1 for t, _ in ha.all if t.startswith("homeassistant/")) >= before + len(bridge.discovery), timeout=5)
        assert bridge.resyncs == resyncs + 1
    peer.close()
    assert_private(ha.all)


def test_wrong_credentials_give_a_clear_error_and_a_not_ready_bridge(write_site, router, mosquitto, secrets_env, caplog):
    secrets_env.setenv("ELDERCARE_MQTT_PASSWORD", "not-the-password")
    site = load_site(write_site())
    alarm, bridge = AlarmService(site), MqttBridge(site)
    with ServerThread(alarm), ServerThread(bridge) as bsrv:
        wait_until(lambda: bridge.broker.refused >= 1, timeout=10)
        r = bsrv.get("/readyz")
        assert r.status_code == 503
        [reason] = [x for x in r.json()["reasons"] if x.startswith("mqtt:")]
        assert f"the broker at 127.0.0.1:{mosquitto.port} refused the login" in reason
        assert "user 'eldercare'" in reason and "check mqtt.username and the secret mqtt_password" in reason
        assert "not-the-password" not in json.dumps(bsrv.get("/status").json())
        assert bsrv.get("/status").json()["mqtt"]["password"] == "environment ELDERCARE_MQTT_PASSWORD"
        assert 'eldercare_mqtt_connected 0.0' in bsrv.get("/metrics").text
    assert any("refused the login" in rec.getMessage() for rec in caplog.records)
    assert "not-the-password" not in caplog.text


def test_tls_to_a_broker_with_its_own_ca_and_a_clear_reason_without_it(write_site, router, mosquitto, secrets_env, tmp_path):
    tls = Mosquitto(tmp_path / "tls", tls=True).start()
    try:
        site = load_site(write_site(port=tls.port, tls=True, ca_file=str(tls.ca)))
        bridge = MqttBridge(site)
        with ServerThread(bridge) as bsrv:
            wait_until(lambda: bridge.broker.connected.is_set(), timeout=10)
            wait_until(lambda: bridge.sent >= len(bridge.discovery), timeout=10)
            assert bsrv.get("/status").json()["mqtt"]["tls"] is True
            assert not [r for r in bsrv.get("/readyz").json()["reasons"] if r.startswith("mqtt:")]
        site = load_site(write_site(port=tls.port, tls=True))  # the system's CAs do not know this broker
        bridge = MqttBridge(site)
        with ServerThread(bridge) as bsrv:
            wait_until(lambda: any("check mqtt.ca_file" in r for r in bsrv.get("/readyz").json()["reasons"]), timeout=10)
            assert not bridge.broker.connected.is_set() and bsrv.get("/readyz").status_code == 503
    finally:
        tls.stop()


def test_entities_of_rooms_no_longer_in_the_site_are_taken_back_and_nothing_else(write_site, router, ha, secrets_env):
    stale = "homeassistant/binary_sensor/eldercare_grandma-flat/attic_fall/config"
    other = "homeassistant/binary_sensor/eldercare_another-flat/attic_fall/config"
    for topic in (stale, other):
        ha.publish(topic, json.dumps({"unique_id": "x", "state_topic": "a/b", "name": "Fall"}), retain=True)
    bridge = MqttBridge(load_site(write_site()))
    with ServerThread(bridge):
        wait_until(lambda: ha.get(stale) == "", timeout=10)
        # its own configs arrive and stay (a count of discovered(ha) also holds the other flat's)
        wait_until(lambda: all(ha.get(t) for t, _ in bridge.discovery), timeout=10)
        assert bridge.removed == [stale]
        assert json.loads(ha.get(other))["unique_id"] == "x"
        assert all(ha.get(t) for t, _ in bridge.discovery)  # its own configs are left alone
