import re
import subprocess
import sys
import threading
import time

from helpers.procs import ROOT
from services.common import keys
from services.common.bus import Bus
from services.common.config.site import BusConfig
from services.common.messages import ServiceStatus


def peer(role, router, seconds):
    return subprocess.Popen([sys.executable, str(ROOT / "tests" / "helpers" / "bus_peer.py"), role, router.endpoint, str(seconds),
                             str(router.passwords)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_two_processes_exchange_typed_messages_across_a_router_restart(router):
    sub = peer("sub", router, 14)
    assert sub.stdout.readline().strip() == "ready"
    pub = peer("pub", router, 11)
    time.sleep(3.0)
    router.restart(down_s=1.5)
    out, _ = sub.communicate(timeout=40)
    pub.wait(timeout=20)
    got = [int(m.group(1)) for m in re.finditer(r"^got (\d+) peer (\d+)$", out, re.M)]
    values = {int(m.group(1)): int(m.group(2)) for m in re.finditer(r"^got (\d+) peer (\d+)$", out, re.M)}
    assert got, out
    assert all(values[s] == s * 10 for s in got)  # typed fields survive the trip
    assert got == sorted(got)
    # a gap while the router was down, then messages flow again
    gaps = [b - a for a, b in zip(got, got[1:])]
    assert max(gaps) > 10, "the router restart should have interrupted the stream"
    assert got[-1] > got[gaps.index(max(gaps))] + 20, "messages must flow again after the router came back"
    # garbage on a subscribed key is counted and dropped, the subscriber keeps running
    rejected = [int(x) for x in re.findall(r"stats rejected=(\d+)", out)]
    assert rejected[-1] > 10


def test_handlers_may_publish_from_the_dispatcher_thread():
    """Never call Zenoh inside a Zenoh callback: the bus hands samples to a dispatcher thread."""
    cfg = BusConfig(mode="peer", connect=[], listen=[])
    got = threading.Event()
    with Bus(cfg, "t").open() as bus:
        def echo(key, msg):
            assert threading.current_thread().name.startswith("bus-sub:")
            bus.publish("eldercare/t/status/echo/x", ServiceStatus(service="echo", seq=msg.seq))
        bus.subscribe("eldercare/t/status/ping/x", echo, ServiceStatus)
        bus.subscribe("eldercare/t/status/echo/x", lambda k, m: got.set(), ServiceStatus)
        time.sleep(0.3)
        bus.publish("eldercare/t/status/ping/x", ServiceStatus(service="ping", seq=1))
        assert got.wait(5)


def test_a_failing_handler_is_counted_and_the_subscription_survives():
    cfg = BusConfig(mode="peer", connect=[], listen=[])
    seen = []
    with Bus(cfg, "t").open() as bus:
        def flaky(key, msg):
            seen.append(msg.seq)
            if msg.seq == 1:
                raise RuntimeError("boom")
        stats = bus.subscribe("eldercare/t/x", flaky, ServiceStatus)
        time.sleep(0.3)
        for i in (1, 2):
            bus.publish("eldercare/t/x", ServiceStatus(seq=i))
        deadline = time.monotonic() + 5
        while len(seen) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert seen == [1, 2] and stats.handler_errors == 1


def test_key_helpers_follow_the_layout_and_refuse_bad_chunks():
    assert keys.masks("s", "living", "cam1") == "eldercare/s/living/cam/cam1/masks"
    assert keys.alarm("s", "living", "a-1") == "eldercare/s/living/alarms/a-1"
    assert keys.status("s", "tracker", "living") == "eldercare/s/status/tracker/living"
    for bad in ("@admin", "a/b", "*", ""):
        try:
            keys.tracks("s", bad)
        except ValueError as exc:
            assert "not a valid key-expression chunk" in str(exc)
        else:
            raise AssertionError(bad)
