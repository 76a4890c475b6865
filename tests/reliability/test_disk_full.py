"""A full disk under the alarm store and under notify's outbox (RLIMIT_FSIZE = 0 set on the running
process: no regular file can grow, SQLite's writes fail as on a full disk), with a fall during it:
the alarm is published and notified, the failure is loud, and what was missed is written later."""
from __future__ import annotations

import resource

import httpx

from alarm.conftest import events, feed, peer  # noqa: F401 - fixtures
from alarm.streams import LYING, Person, fall
from helpers.fake_twilio import FakeTwilio
from helpers.inproc import ServerThread, wait_until
from helpers.procs import wait_port
from notify.conftest import fall as fall_event
from notify.harness import Publisher
from services.common.config import load_site
from services.notify.service import NotifyService

from .conftest import Proc, service_site

INF = resource.RLIM_INFINITY


def test_a_fall_while_the_alarm_store_cannot_write_is_published_notified_and_written_when_the_disk_recovers(
        tmp_path, router, service_env, peer, events, feed):  # noqa: F811
    site_path = service_site(tmp_path, router, dwell_s=3.0)
    site = load_site(site_path)
    url = f"http://127.0.0.1:{site.services.alarm.port}"
    alarm = Proc("alarm", "--site", str(site_path))
    notify = NotifyService(site)  # dry-run (no Twilio credentials): rows are recorded as they would be sent
    try:
        with ServerThread(notify):
            wait_port(site.services.alarm.port, 20)
            wait_until(lambda: httpx.get(url + "/readyz").status_code == 200, timeout=20)
            alarm.file_size_limit(0)  # the disk is full from now on
            feed([Person(7, (2.5, 1.5), fall(at=0.5, z_to=LYING))], until=10.0)
            [conf] = wait_until(lambda: [e for e in events.of("confirmed") if e.kind == "fall"], timeout=15)
            assert [e.state for e in events.of(alarm_id=conf.alarm_id)] == ["suspected", "confirmed"]
            ready = httpx.get(url + "/readyz")
            assert ready.status_code == 503
            assert any(r.startswith("store: cannot write") and "alarms.db" in r for r in ready.json()["reasons"]), ready.json()
            status = httpx.get(url + "/status").json()
            assert status["store"]["error"] and status["store"]["held"] >= 2
            assert "ALARM STORE FAILING" in alarm.output() and "Traceback" not in alarm.output()
            # the fault is told: every room is "not watched" (alarms cannot be stored), through notify
            faults = wait_until(lambda: {e.room: e for e in events.of("confirmed") if e.kind == "not_watching"}
                                if len({e.room for e in events.of("confirmed") if e.kind == "not_watching"}) == 2 else None)
            assert all("cannot be stored" in e.reason for e in faults.values())
            sent = wait_until(lambda: [r for r in notify.outbox.rows(conf.alarm_id) if r.purpose == "alarm" and r.state == "dry-run"])
            assert "may have fallen" in sent[0].text
            fault_text = wait_until(lambda: [r.text for r in notify.outbox.rows(faults["living"].alarm_id) if r.state == "dry-run"])
            assert fault_text[0].startswith("eldercare is not watching Living room since ") and "cannot be stored" in fault_text[0]
            assert httpx.get(f"{url}/alarms/{conf.alarm_id}").status_code == 404  # not on disk yet

            alarm.file_size_limit(INF)  # the disk has room again
            wait_until(lambda: httpx.get(url + "/readyz").status_code == 200, timeout=10)
            stored = httpx.get(f"{url}/alarms/{conf.alarm_id}").json()
            assert [c["state"] for c in stored["history"]] == ["suspected", "confirmed"]
            for room, ev in faults.items():
                wait_until(lambda: httpx.get(f"{url}/alarms/{ev.alarm_id}").json()["state"] == "resolved")
            back = wait_until(lambda: [r.text for r in notify.outbox.rows(faults["living"].alarm_id) if r.purpose == "resolved"])
            assert back[0].startswith("eldercare is watching Living room again")
            assert "alarm store writes again" in alarm.output()
    finally:
        alarm.stop()


def test_notifications_go_out_while_the_outbox_cannot_write_and_are_recorded_when_it_can(tmp_path, router, service_env):
    with FakeTwilio() as fake:
        service_env.setenv("ELDERCARE_TWILIO_ACCOUNT_SID", fake.account_sid)
        service_env.setenv("ELDERCARE_TWILIO_AUTH_TOKEN", fake.auth_token)
        site_path = service_site(tmp_path, router, notify={"twilio_base_url": fake.url})
        site = load_site(site_path)
        url = f"http://127.0.0.1:{site.services.notify.port}"
        notify = Proc("notify", "--site", str(site_path))
        pub = Publisher(router)
        try:
            wait_port(site.services.notify.port, 20)
            wait_until(lambda: "eldercare/grandma-flat/*/alarms/*" in httpx.get(url + "/status").json()["bus"]["subscriptions"], timeout=20)
            notify.file_size_limit(0)
            pub.publish_until(fall_event("confirmed", alarm_id="fall-disk-1"), lambda: fake.created("Messages"), timeout=15)
            [sms] = fake.created("Messages")
            assert "may have fallen" in sms.params["Body"]
            ready = httpx.get(url + "/readyz")
            assert ready.status_code == 503 and any(r.startswith("outbox: cannot write") for r in ready.json()["reasons"]), ready.json()
            assert "OUTBOX FAILING" in notify.output()
            notify.file_size_limit(INF)
            wait_until(lambda: httpx.get(url + "/readyz").status_code == 200, timeout=10)
            rows = httpx.get(url + "/notifications", params={"alarm": "fall-disk-1"}).json()["notifications"]
            assert [(r["channel"], r["state"], r["provider_id"]) for r in rows] == [("sms", "sent", sms.sid)]
            pub.publish(fall_event("confirmed", alarm_id="fall-disk-1"))
            assert len(fake.created("Messages")) == 1  # recorded: the repeat is not sent again
        finally:
            pub.close()
            notify.stop()
