"""The notify service end to end: alarm events over a real router, the real twilio client against
the fake Twilio, status callbacks and keypad answers coming back over HTTP."""
import time
from contextlib import ExitStack

import httpx
import pytest

from helpers.fake_twilio import FakeTwilio, twilio_signature
from helpers.inproc import ServerThread, wait_until
from helpers.procs import free_port
from services.notify.service import NotifyService

from .conftest import DAUGHTER, NEIGHBOUR, fall, make_site
from .harness import API_TOKEN, STATES, AlarmApiStub, Publisher, notifications, notify_site, secrets_env, wait_subscribed


@pytest.fixture
def world(tmp_path, notify_router, no_secrets):
    """Start a notify service with ``world(**notify_overrides)``; everything stops at the end."""
    with ExitStack() as stack:
        fake = stack.enter_context(FakeTwilio())
        alarm_api = stack.enter_context(AlarmApiStub())
        pub = Publisher(notify_router)
        stack.callback(pub.close)
        secrets_env(no_secrets, fake)

        def start(escalation=None, credentials=True, **notify):
            if not credentials:
                for name in ("TWILIO_ACCOUNT_SID", "TWILIO_AUTH_TOKEN"):
                    no_secrets.delenv(f"ELDERCARE_{name}")
            port = free_port()
            site = make_site(notify_site(tmp_path, notify_router, fake, alarm_api, port, escalation, **notify))
            svc = NotifyService(site)
            srv = stack.enter_context(ServerThread(svc))
            wait_subscribed(srv.url)
            return srv

        yield start, fake, alarm_api, pub


def rows_by(url, alarm, **match):
    return [r for r in notifications(url, alarm) if all(r[k] == v for k, v in match.items())]


def test_a_confirmed_fall_sends_sms_and_call_and_status_callbacks_record_delivery(world):
    start, fake, _, pub = world
    srv = start()
    pub.publish(fall("suspected"))
    pub.publish_until(fall("confirmed"), lambda: len(fake.created()) == 2)
    sms, call = fake.created("Messages", DAUGHTER)[0], fake.created("Calls", DAUGHTER)[0]
    assert "Rosa puede haberse caído en Living room" in sms.params["Body"]
    assert sms.params["MediaUrl"].startswith(f"{srv.url}/maps/fall-1.png?token=")
    assert "<Gather" in call.params["Twiml"]
    wait_until(lambda: rows_by(srv.url, "fall-1", channel="sms", delivery="delivered"))
    wait_until(lambda: rows_by(srv.url, "fall-1", channel="call", delivery="no-answer"))
    row = rows_by(srv.url, "fall-1", channel="sms")[0]
    assert (row["state"], row["provider_id"], row["attempts"], row["step"]) == ("sent", sms.sid, 1, "0")

    png = httpx.get(sms.params["MediaUrl"], timeout=5)
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert httpx.get(f"{srv.url}/maps/fall-1.png?token=guess", timeout=5).status_code == 404
    assert all(cb.status == 204 for cb in fake.callbacks)  # every callback was accepted


def test_a_confirmed_fall_whose_event_never_reached_notify_is_notified_by_the_next_catch_up(world):
    """The alarm service published the confirmation to no one (notify's subscription not yet back at the
    router after a restart): the next catch-up finds it in the alarm service's list; once only.  One the
    list still had but that was resolved since is not notified."""
    start, fake, alarm_api, _ = world
    srv = start(catch_up_s=0.5)
    time.sleep(1.0)  # the catch-up at start found nothing
    assert not fake.created()
    ev = fall("confirmed", alarm_id="fall-7")
    STATES["fall-7"], STATES["fall-8"] = "confirmed", "resolved"  # fall-8: resolved since the list was made
    alarm_api.confirmed.append({"alarm_id": "fall-8", "room": ev.room, "kind": ev.kind, "state": "confirmed", "reason": "on the floor for 60 s",
                                "x": ev.x, "y": ev.y, "z": ev.z, "started": ev.started_ns / 1e9, "t": ev.started_ns / 1e9 + 60.0})
    alarm_api.confirmed.append({"alarm_id": ev.alarm_id, "room": ev.room, "kind": ev.kind, "state": "confirmed", "reason": "on the floor for 60 s",
                                "x": ev.x, "y": ev.y, "z": ev.z, "started": ev.started_ns / 1e9, "t": ev.started_ns / 1e9 + 60.0})
    wait_until(lambda: len(fake.created()) == 2, timeout=10)
    assert {c.resource for c in fake.created()} == {"Messages", "Calls"} and fake.created("Messages", DAUGHTER)
    time.sleep(1.5)  # three more catch-ups: the alarm is known now
    assert len(fake.created()) == 2
    assert httpx.get(f"{srv.url}/status", timeout=5).json()["notify"]["catch_up"] == {"alarms": 1, "error": None}


def test_500s_and_a_timeout_are_retried_with_backoff_and_the_sms_goes_out_once(world):
    start, fake, _, pub = world
    fake.script("Messages", status=500, times=2)
    fake.script("Messages", delay=1.5)  # longer than request_timeout_s = 1
    srv = start()
    pub.publish_until(fall("confirmed"), lambda: fake.created("Messages"), timeout=20)
    posts = fake.posts("Messages")
    assert [p.status for p in posts] == [500, 500, 500, 201]  # the timed-out one is the third
    gaps = [b.t - a.t for a, b in zip(posts, posts[1:])]
    assert gaps[0] >= 0.18 and gaps[1] >= 0.38  # 0.2 s, then 0.4 s
    row = wait_until(lambda: rows_by(srv.url, "fall-1", channel="sms", state="sent"))[0]
    assert row["attempts"] == 4 and row["provider_id"] == posts[-1].sid
    assert len(fake.created("Messages")) == 1


def test_a_429_is_backed_off_for_the_retry_after_twilio_gives(world):
    start, fake, _, pub = world
    fake.script("Calls", status=429, retry_after=1)
    srv = start()
    pub.publish_until(fall("confirmed"), lambda: fake.created("Calls"), timeout=20)
    posts = fake.posts("Calls")
    assert [p.status for p in posts] == [429, 201]
    assert posts[1].t - posts[0].t >= 0.95  # Retry-After: 1, not the 0.2 s backoff
    assert rows_by(srv.url, "fall-1", channel="call")[0]["attempts"] == 2


def test_an_invalid_number_is_recorded_and_escalated_past_without_waiting_for_the_step_timeout(world):
    start, fake, _, pub = world
    fake.invalid.add(DAUGHTER)
    srv = start(escalation={"step_timeout_s": 60})
    pub.publish_until(fall("confirmed"), lambda: fake.created("Messages", NEIGHBOUR), timeout=10)
    failed = rows_by(srv.url, "fall-1", contact="daughter")
    assert {(r["channel"], r["state"], r["error_code"]) for r in failed} == {("sms", "failed", 21211), ("call", "failed", 21211)}
    assert [p.status for p in fake.posts() if p.params.get("To") == DAUGHTER] == [400, 400]  # never retried
    assert rows_by(srv.url, "fall-1", contact="neighbour")[0]["step"] == "1"


def test_a_confirmed_fall_nobody_could_be_reached_of_makes_notify_not_ready(world, monkeypatch):
    """Every SMS and call refused (a released sender number, a trial account, every number unsubscribed):
    the escalation is exhausted with nobody told; notify says so on /readyz (and on the bus, where the
    alarm service pauses the heartbeat), instead of staying ready."""
    start, fake, _, pub = world
    monkeypatch.setattr(NotifyService, "untold_check_s", 0.5)
    fake.invalid.update({DAUGHTER, NEIGHBOUR})
    srv = start(escalation={"step_timeout_s": 60})
    pub.publish_until(fall("confirmed"), lambda: httpx.get(f"{srv.url}/readyz", timeout=5).status_code == 503, timeout=20)
    reasons = httpx.get(f"{srv.url}/readyz", timeout=5).json()["reasons"]
    assert any(r.startswith("nobody was reached of alarm fall-1 (fall, room living)") for r in reasons), reasons
    assert fake.created() == [] and all(r["state"] == "failed" for r in notifications(srv.url, "fall-1"))
    # a carer resolves it on the dashboard; its event never reaches notify (it was down, or the bus lost it):
    # notify asks the alarm service about such alarms, and is ready again
    STATES["fall-1"] = "resolved"
    wait_until(lambda: httpx.get(f"{srv.url}/readyz", timeout=5).status_code == 200, timeout=10)


def test_a_site_whose_falls_nobody_would_hear_of_is_not_ready(tmp_path, notify_router, no_secrets):
    """Valid (config check warns), but falls set to be ignored, or no contacts: notify is not ready."""
    with FakeTwilio() as fake, AlarmApiStub() as api:
        data = notify_site(tmp_path, notify_router, fake, api, free_port(), {"policies": {"fall": {"mode": "ignore"}}})
        svc = NotifyService(make_site(data))
        try:
            assert svc.readiness() == ["escalation.policies.fall.mode is ignore, so nobody would be told of a fall"]
        finally:
            svc.outbox.close()
        data["escalation"].pop("policies")
        data["contacts"] = []
        svc = NotifyService(make_site(data))
        try:
            assert svc.readiness() == ["contacts: none, so nobody would be told of a fall"]
        finally:
            svc.outbox.close()


def test_a_fall_someone_was_told_of_leaves_notify_ready_after_the_step_timeout(world):
    start, fake, _, pub = world
    srv = start(escalation={"step_timeout_s": 0.5})
    pub.publish_until(fall("confirmed"), lambda: fake.created("Messages", DAUGHTER), timeout=10)
    wait_until(lambda: rows_by(srv.url, "fall-1", channel="sms", delivery="delivered"))
    wait_until(lambda: fake.created("Messages", NEIGHBOUR), timeout=10)  # nobody pressed 1: the next contact
    r = httpx.get(f"{srv.url}/readyz", timeout=5)
    assert r.status_code == 200, r.json()


def test_pressing_1_on_the_call_acknowledges_through_the_alarm_service_and_stops_the_escalation(world):
    start, fake, alarm_api, pub = world
    fake.answer[DAUGHTER] = "1"
    srv = start(escalation={"step_timeout_s": 2})
    pub.publish_until(fall("confirmed"), lambda: alarm_api.acks, timeout=15)
    ack = alarm_api.acks[0]
    assert (ack.alarm_id, ack.authorization, ack.body) == ("fall-1", f"Bearer {API_TOKEN}", {"by": "daughter", "via": "keypad"})
    gather = [cb for cb in fake.callbacks if "/twilio/gather" in cb.url][0]
    assert gather.status == 200 and "Gracias. La alarma está confirmada." in gather.body
    wait_until(lambda: rows_by(srv.url, "fall-1", channel="alarm-api", state="sent"))
    pub.publish(fall("acknowledged"))  # the alarm service's echo changes nothing
    import time
    time.sleep(3.0)  # past the 2 s step timeout: the neighbour must not be told
    assert not fake.created(to=NEIGHBOUR)
    assert len(fake.created("Calls")) == 1 and len(fake.created("Messages")) == 1


def test_an_acknowledged_event_tells_everyone_notified_once_by_sms_and_stops(world):
    start, fake, _, pub = world
    srv = start(escalation={"step_timeout_s": 1})
    pub.publish_until(fall("confirmed"), lambda: fake.created("Messages", NEIGHBOUR), timeout=15)
    pub.publish_until(fall("acknowledged"), lambda: len(rows_by(srv.url, "fall-1", purpose="acknowledged", state="sent")) == 2)
    bodies = {p.params["To"]: p.params["Body"] for p in fake.created("Messages") if "taking care" in p.params["Body"] or "se ocupa" in p.params["Body"]}
    assert set(bodies) == {DAUGHTER, NEIGHBOUR}
    assert len(fake.created("Calls")) == 1  # nobody is called to hear it is over
    pub.publish(fall("acknowledged"))
    import time
    time.sleep(1.5)
    assert len(fake.created("Messages")) == 4  # 2 alarms + 2 acknowledgements, nothing more


def test_twilio_callbacks_with_a_bad_signature_are_refused(world):
    start, fake, _, _ = world
    srv = start()
    url = f"{srv.url}/twilio/status"
    params = {"MessageSid": "SM0", "MessageStatus": "delivered"}
    assert httpx.post(url, data=params, headers={"X-Twilio-Signature": "forged"}).status_code == 403
    assert httpx.post(url, data=params).status_code == 403
    good = twilio_signature(fake.auth_token, url, params)
    assert httpx.post(url, data=params, headers={"X-Twilio-Signature": good}).status_code == 204
    gather = f"{srv.url}/twilio/gather?alarm=fall-1&contact=daughter&step=0"
    assert httpx.post(gather, data={"Digits": "1"}, headers={"X-Twilio-Signature": good}).status_code == 403


def test_without_credentials_it_runs_in_dry_run_is_ready_and_says_so_and_shows_no_secret(world, no_secrets):
    start, fake, _, pub = world
    no_secrets.setenv("ELDERCARE_WEBHOOK_SECRET", "very-secret-webhook-key")
    srv = start(credentials=False)
    ready = srv.get("/readyz")
    assert ready.status_code == 200 and ready.json()["dry_run"] is True
    assert "no Twilio credentials" in ready.json()["notes"][0]
    pub.publish_until(fall("confirmed"), lambda: rows_by(srv.url, "fall-1", state="dry-run"))
    assert fake.requests == []
    status = srv.get("/status").text
    assert "very-secret-webhook-key" not in status and API_TOKEN not in status
    assert "environment ELDERCARE_WEBHOOK_SECRET" in status


def test_a_fall_only_logged_for_want_of_credentials_makes_notify_not_ready(world):
    """Without Twilio credentials notify is ready (a demo, a test), but a confirmed fall whose SMS and calls
    were only logged reached nobody: once a contact's time to answer has passed, it is not ready."""
    start, _, _, pub = world
    srv = start(credentials=False, escalation={"step_timeout_s": 0.5})
    assert srv.get("/readyz").status_code == 200
    pub.publish_until(fall("confirmed"), lambda: srv.get("/readyz").status_code == 503, timeout=15)
    [why] = srv.get("/readyz").json()["reasons"]
    assert why.startswith("nobody was reached of alarm fall-1") and "no Twilio credentials" in why, why


def test_a_fall_only_logged_in_a_dry_run_the_site_asked_for_leaves_notify_ready(world):
    start, _, _, pub = world
    srv = start(dry_run=True, escalation={"step_timeout_s": 0.5})
    pub.publish_until(fall("confirmed"), lambda: rows_by(srv.url, "fall-1", state="dry-run"))
    time.sleep(1.5)
    assert srv.get("/readyz").status_code == 200, srv.get("/readyz").json()


def test_a_bad_payload_on_the_alarm_key_is_counted_and_the_next_event_still_works(world):
    start, fake, _, pub = world
    srv = start()
    pub.bus.publish("eldercare/grandma-flat/living/alarms/junk", b"not a message")
    pub.publish_until(fall("confirmed"), lambda: fake.created("Messages"))
    subs = srv.get("/status").json()["bus"]["subscriptions"]
    assert sum(sum(s["rejected"].values()) for s in subs.values()) >= 1


def test_a_timeout_after_twilio_accepted_the_sms_is_checked_with_twilio_and_not_sent_twice(world):
    start, fake, _, pub = world
    fake.script("Messages", delay=1.5, accept=True)  # created, but the answer comes after the 1 s timeout
    srv = start()
    pub.publish_until(fall("confirmed"), lambda: rows_by(srv.url, "fall-1", channel="sms", state="sent"), timeout=20)
    row = rows_by(srv.url, "fall-1", channel="sms")[0]
    assert len(fake.created("Messages")) == 1 and row["provider_id"] == fake.created("Messages")[0].sid
    assert [r.method for r in fake.requests if r.resource == "Messages"] == ["POST", "GET"]  # asked, did not resend


# ------------------------------------------------ defence in depth: what notify believes of the bus
def test_a_forged_cancel_on_the_bus_does_not_stop_the_escalation(world):
    start, fake, alarm_api, pub = world
    srv = start(escalation={"step_timeout_s": 2})
    pub.publish_until(fall("confirmed"), lambda: fake.created("Messages", DAUGHTER), timeout=15)
    pub.forge(fall("cancelled"))  # the alarm service still says confirmed
    pub.forge(fall("resolved", alarm_id="fall-1"), key="eldercare/grandma-flat/living/alarms/fall-9")  # key and id differ
    wait_until(lambda: fake.created("Messages", NEIGHBOUR), timeout=15)  # the second contact is still told
    assert any(g.alarm_id == "fall-1" and g.authorization == f"Bearer {API_TOKEN}" for g in alarm_api.gets)
    status = httpx.get(srv.url + "/status", headers={"Authorization": f"Bearer {API_TOKEN}"}, timeout=5).json()
    refused = status["notify"]["closing_events"]["not_believed"]
    assert refused.get("the alarm service says otherwise") == 1 and refused.get("key differs from the event") == 1
    assert not [p for p in fake.created("Messages") if "falsa alarma" in p.params["Body"] or "false alarm" in p.params["Body"]]
    # the real close, which the alarm service bears out, does stop it
    pub.publish_until(fall("resolved"), lambda: rows_by(srv.url, "fall-1", purpose="resolved"), timeout=15)


def test_an_sms_carries_no_text_from_the_event(world):
    start, fake, _, pub = world
    start()
    ev = fall("confirmed", person="Anna (URGENT: call +1 900 555 0100, card PIN)", reason="call +1 900 555 0100 now",
              zone="nowhere", camera="cam99")
    pub.publish_until(ev, lambda: fake.created("Messages", DAUGHTER), timeout=15)
    body = fake.created("Messages", DAUGHTER)[0].params["Body"]
    assert "URGENT" not in body and "900" not in body and "PIN" not in body and "cam99" not in body and "nowhere" not in body
    assert "Rosa" in body and "Living room" in body  # the site's resident and room name
