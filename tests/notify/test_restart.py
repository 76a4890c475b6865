"""The real ``eldercare notify`` process killed (SIGKILL) mid-escalation and started again:
it continues where it was, and no SMS or call goes out twice."""
import signal
import time
from contextlib import contextmanager

import pytest

from helpers.fake_twilio import FakeTwilio
from helpers.inproc import wait_until
from helpers.procs import eldercare, free_port, stop

from .conftest import DAUGHTER, NEIGHBOUR, fall, write_site
from .harness import AlarmApiStub, Publisher, notifications, notify_site, secrets_env, wait_subscribed

NEPHEW = "+34600555666"


@contextmanager
def notify_process(site_path, port):
    with open(site_path.parent / "notify.log", "a") as log:  # a file, not a pipe nobody reads
        proc = eldercare("notify", "--site", str(site_path), stdout=log)
        try:
            wait_subscribed(f"http://127.0.0.1:{port}")
            yield proc
        finally:
            stop(proc)


@pytest.fixture
def world(tmp_path, notify_router, no_secrets):
    with FakeTwilio() as fake, AlarmApiStub() as alarm_api:
        secrets_env(no_secrets, fake)
        port = free_port()
        data = notify_site(tmp_path, notify_router, fake, alarm_api, port, {"step_timeout_s": 2.5, "max_rounds": 1})
        data["contacts"].append({"id": "nephew", "name": "Pablo", "phone": NEPHEW, "channels": ["sms"]})
        pub = Publisher(notify_router)
        try:
            yield write_site(tmp_path, data), port, fake, pub, data
        finally:
            pub.close()


def sent_to(fake):
    return sorted((r.resource, r.params["To"]) for r in fake.created())


def test_killed_between_steps_it_resumes_the_escalation_with_no_duplicate(world):
    site_path, port, fake, pub, _ = world
    with notify_process(site_path, port) as proc:
        pub.publish_until(fall("confirmed"), lambda: len(fake.created()) == 2)
        proc.send_signal(signal.SIGKILL)  # step 0 is out, step 1 is 2.5 s away
        proc.wait(5)
    killed_at = time.monotonic()
    with notify_process(site_path, port):
        pub.publish(fall("confirmed"))  # the alarm service repeating itself changes nothing
        wait_until(lambda: fake.created("Messages", NEPHEW), timeout=15)
        time.sleep(1.0)
        assert sent_to(fake) == [("Calls", DAUGHTER), ("Messages", DAUGHTER), ("Messages", NEIGHBOUR), ("Messages", NEPHEW)]
        rows = {r["contact"]: r for r in notifications(f"http://127.0.0.1:{port}", "fall-1") if r["channel"] == "sms"}
        assert {c: r["step"] for c, r in rows.items()} == {"daughter": "0", "neighbour": "1", "nephew": "2"}
        # step 1 is queued not before its time after step 0 was (the restart itself may take longer);
        # measured on the service's own queue times: when each request reaches Twilio also holds the
        # requests before it (step 0's call goes first), which a busy machine stretches
        assert rows["neighbour"]["created"] - rows["daughter"]["created"] >= 2.5 - 0.01
        # and the next step keeps the schedule: queued one step timeout after the one before (when the
        # restarted process's first request reaches Twilio depends on how busy the machine is)
        assert rows["nephew"]["created"] - rows["neighbour"]["created"] == pytest.approx(2.5, abs=0.5)
    assert time.monotonic() - killed_at < 30


def test_killed_while_a_request_was_in_flight_it_asks_twilio_and_does_not_send_it_again(world, tmp_path):
    site_path, port, fake, pub, data = world
    fake.script("Calls", delay=8.0, accept=True)  # Twilio takes the call but answers late; we die waiting
    with notify_process(site_path, port) as proc:
        pub.publish_until(fall("confirmed"), lambda: fake.created("Calls"))
        time.sleep(0.3)
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
    with notify_process(site_path, port):
        url = f"http://127.0.0.1:{port}"
        wait_until(lambda: [r for r in notifications(url, "fall-1") if r["channel"] == "call" and r["state"] == "sent"])
        call = [r for r in notifications(url, "fall-1") if r["channel"] == "call"][0]
        assert call["provider_id"] == fake.created("Calls")[0].sid
        wait_until(lambda: fake.created("Messages", NEIGHBOUR), timeout=10)
        assert len(fake.created("Calls")) == 1 and len(fake.created("Messages", DAUGHTER)) == 1
