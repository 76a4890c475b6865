"""The issue's poison messages against the running alarm service over a real router: dropped and
counted, the dispatchers live on, readiness stays true, and a fall right after is alarmed."""
from __future__ import annotations

import json
import struct

from alarm.conftest import events, feed, peer, write_site  # noqa: F401 - fixtures
from alarm.streams import Person, fall
from helpers.inproc import ServerThread, wait_until
from services.alarm.service import AlarmService
from services.common import keys
from services.common.config import load_site


def envelope(header: bytes) -> bytes:
    return b"ECM\x01" + struct.pack(">I", len(header)) + header


DEEP = envelope(b'{"kind":"tracks","v":1,"t":1,"seq":1,"body":{"tracks":' + b"[" * 1000 + b"]" * 1000 + b"}}")
INFINITY = envelope(b'{"kind":"tracks","v":1,"t":1,"seq":1,"body":{"tracks":[{"$blob": Infinity}]}}')
EPOCH = envelope(json.dumps({"kind": "camera-state", "v": 1, "t": 10**25, "seq": 1, "body": {"state": "online"}}).encode())


def test_poison_messages_are_dropped_and_a_fall_right_after_is_alarmed(write_site, peer, events, feed):  # noqa: F811
    svc = AlarmService(load_site(write_site(dwell_s=60.0)))
    with ServerThread(svc) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        for _ in range(3):
            peer.publish(keys.tracks("grandma-flat", "living"), DEEP)
            peer.publish(keys.tracks("grandma-flat", "living"), INFINITY)
            peer.publish(keys.camera_state("grandma-flat", "living", "cam1"), EPOCH)
        subs = lambda: srv.get("/status").json()["bus"]["subscriptions"]  # noqa: E731
        wait_until(lambda: sum(subs()[keys.all_tracks("grandma-flat")]["rejected"].values()) == 6)
        wait_until(lambda: sum(subs()[keys.all_camera_states("grandma-flat")]["rejected"].values()) == 3)
        rejected = subs()[keys.all_tracks("grandma-flat")]["rejected"]
        assert any("nested 1002 deep" in r for r in rejected) and any("not a number JSON allows" in r for r in rejected), rejected
        assert all(s["handler_errors"] == 0 and s["dispatcher"]["deaths"] == 0 for s in subs().values())
        assert srv.get("/readyz").status_code == 200
        feed([Person(4, (2.5, 1.5), fall(at=0.5))], until=3.0)
        [sus] = wait_until(lambda: events.of("suspected"))
        assert sus.track_id == 4
