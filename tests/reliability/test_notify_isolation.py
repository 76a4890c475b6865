"""One bad alarm never holds back another's notifications."""
from __future__ import annotations

from helpers.inproc import ServerThread, wait_until
from notify.conftest import fall
from notify.harness import Publisher, wait_subscribed
from services.common import keys
from services.common.config import load_site
from services.common.messages import encode
from services.notify.service import NotifyService

from .conftest import service_site


def sent(svc, alarm_id):
    return [r for r in svc.outbox.rows(alarm_id) if r.purpose == "alarm" and r.state == "dry-run"]


def test_an_alarm_from_the_year_3e9_is_refused_on_the_bus_and_the_real_one_is_sent(tmp_path, router, service_env):
    svc = NotifyService(load_site(service_site(tmp_path, router)))
    pub = Publisher(router)
    try:
        with ServerThread(svc) as srv:
            wait_subscribed(srv.url)
            bad = fall("confirmed", alarm_id="fall-bad")
            object.__setattr__(bad, "started_ns", 10**25)  # what a broken sender puts on the bus
            pub.bus.publish(keys.alarm("grandma-flat", "living", "fall-bad"), encode(bad))
            pub.publish_until(fall("confirmed", alarm_id="fall-real"), lambda: sent(svc, "fall-real"))
            sub = srv.get("/status").json()["bus"]["subscriptions"]["eldercare/grandma-flat/*/alarms/*"]
            assert sub["rejected"] and sub["handler_errors"] == 0 and svc.outbox.rows("fall-bad") == []
    finally:
        pub.close()


def test_an_alarm_whose_handling_breaks_never_blocks_another_one_ticked_with_it(tmp_path, router, service_env):
    svc = NotifyService(load_site(service_site(tmp_path, router)))
    with ServerThread(svc):
        bad = fall("confirmed", alarm_id="fall-bad")
        object.__setattr__(bad, "started_ns", 10**25)  # a bug upstream of decoding: the text's time is "?", it is sent
        svc._on_event(keys.alarm("grandma-flat", "living", "fall-bad"), bad)
        [row] = wait_until(lambda: sent(svc, "fall-bad"))
        assert "since ?" in row.text
        advance = svc.core._advance

        def broken(case, now):  # a bug in one case's escalation step
            if case.alarm_id == "fall-bad":
                raise ValueError("year 316889355 is out of range")
            return advance(case, now)
        svc.core._advance = broken
        svc._on_event(keys.alarm("grandma-flat", "living", "fall-real"), fall("confirmed", alarm_id="fall-real"))
        wait_until(lambda: sent(svc, "fall-real"))
        for case in svc.core.cases.values():
            case.step_started -= 3600  # both steps time out in the same tick
        wait_until(lambda: len({r.step for r in svc.outbox.rows("fall-real")}) == 2, timeout=10)
        assert svc.core.broken["fall-bad"] >= 1
        assert all(w["state"] in ("alive", "finished") for w in svc.supervisor.stats().values())
