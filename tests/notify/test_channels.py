"""Channels: the real twilio client against the fake Twilio, webhooks against a real HTTP server."""
import hashlib
import hmac
import json
import threading
import time
import xml.etree.ElementTree as ET
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from helpers.fake_twilio import FakeTwilio
from helpers.procs import free_port
from services.common.config import Contact, NotifyConfig
from services.notify.channels import Twilio, Webhook, retry_after
from services.notify.outbox import Row
from services.notify.texts import Texts

ANA = Contact(id="ana", name="Ana", phone="+34600111222", language="es", channels=["sms", "call"], webhook_url="http://127.0.0.1:1/x")


def row(channel="sms", text="ALARMA: Rosa en el suelo", **kw) -> Row:
    base = dict(id=1, alarm_id="fall-1", step="0", contact="ana", channel=channel, purpose="alarm", language="es", text=text,
                data={"kind": "fall", "room": "living"}, state="sending", attempts=1, next_attempt=0.0, created=0.0, updated=0.0,
                sent_at=None, provider_id=None, delivery=None, error=None, error_code=None)
    return Row(**{**base, **kw})


@pytest.fixture(scope="module")
def fake():
    with FakeTwilio() as f:
        yield f


def twilio(fake, **cfg) -> Twilio:
    conf = NotifyConfig(twilio_from="+15005550006", twilio_base_url=fake.url, request_timeout_s=0.5, **cfg)
    return Twilio(conf, fake.account_sid, fake.auth_token, Texts(), time.time)


def test_sms_goes_through_the_real_client_to_messages_json(fake):
    result = twilio(fake).sms(row(), ANA)
    assert result.outcome == "sent" and result.provider_id.startswith("SM") and result.delivery == "queued"
    req = fake.created("Messages")[-1]
    assert req.params["To"] == "+34600111222" and req.params["From"] == "+15005550006" and req.params["Body"] == "ALARMA: Rosa en el suelo"
    assert fake.messages[result.provider_id]["status"] in ("queued", "sent", "delivered")


@pytest.mark.parametrize("trouble,expected_error", [
    (dict(status=500), "HTTP 500"),
    (dict(status=503), "HTTP 503"),
    (dict(delay=1.5), "network error: ReadTimeout"),
])
def test_server_errors_and_timeouts_are_retried(fake, trouble, expected_error):
    fake.script("Messages", **trouble)
    result = twilio(fake).sms(row(), ANA)
    assert result.outcome == "retry" and expected_error in result.error


def test_429_is_retried_after_the_time_twilio_asks_for(fake):
    fake.script("Calls", status=429, retry_after=7)
    result = twilio(fake).call(row("call"), ANA)
    assert (result.outcome, result.code, result.retry_after) == ("retry", 20429, 7.0)


def test_an_invalid_number_is_a_permanent_failure_with_twilios_code(fake):
    fake.invalid.add("+34600999999")
    bad = ANA.model_copy(update={"phone": "+34600999999"})
    result = twilio(fake).sms(row(), bad)
    assert (result.outcome, result.code) == ("failed", 21211)
    assert "is not a valid phone number" in result.error


def test_wrong_credentials_are_retried_and_say_so(fake):
    conf = NotifyConfig(twilio_from="+15005550006", twilio_base_url=fake.url, request_timeout_s=0.5)
    result = Twilio(conf, fake.account_sid, "wrong-token", Texts(), time.time).sms(row(), ANA)
    assert result.outcome == "retry" and result.code == 20003 and "check the credentials" in result.error


def test_a_call_speaks_the_message_repeatedly_inside_a_keypad_gather(fake):
    t = twilio(fake, public_base_url="https://notify.example.org", call_repeats=2)
    result = t.call(row("call"), ANA)
    assert result.outcome == "sent" and result.provider_id.startswith("CA")
    params = fake.created("Calls")[-1].params
    assert params["StatusCallback"] == "https://notify.example.org/twilio/status"
    gather = ET.fromstring(params["Twiml"]).find("Gather")
    assert gather.get("numDigits") == "1"
    assert gather.get("action") == "https://notify.example.org/twilio/gather?alarm=fall-1&contact=ana&step=0"
    says = [s.text for s in gather.findall("Say")]
    assert says == ["ALARMA: Rosa en el suelo"] * 2 + ["Pulse 1 para confirmar la alarma."]
    assert {s.get("language") for s in gather.findall("Say")} == {"es-ES"}


def test_without_credentials_sms_and_calls_are_dry_run_and_nothing_reaches_twilio(fake):
    before = len(fake.requests)
    t = Twilio(NotifyConfig(twilio_from="+15005550006", twilio_base_url=fake.url), None, None, Texts(), time.time)
    assert t.dry_run and "twilio_account_sid, twilio_auth_token not set" in t.dry_run_reason()
    assert t.sms(row(), ANA).outcome == "dry-run" and t.call(row("call"), ANA).outcome == "dry-run"
    assert len(fake.requests) == before


def test_find_sent_finds_a_message_twilio_accepted_and_not_one_it_never_saw(fake):
    t = twilio(fake)
    sent = t.sms(row(text="unique text 1"), ANA)
    assert t.find_sent(row(text="unique text 1"), ANA, since=time.time() - 5) == sent.provider_id
    assert t.find_sent(row(text="never sent"), ANA, since=time.time() - 5) is None


@pytest.mark.parametrize("value,expected", [("3", 3.0), ("0", 0.0), (None, None), ("soon", None),
                                            ("Thu, 01 Jan 1970 00:01:40 GMT", 40.0)])
def test_retry_after_reads_seconds_and_http_dates(value, expected):
    assert retry_after(value, now=60.0) == expected


class _Hook(BaseHTTPRequestHandler):
    received: list = []
    status = 200

    def do_POST(self):
        body = self.rfile.read(int(self.headers["Content-Length"]))
        type(self).received.append((dict(self.headers), body))
        self.send_response(type(self).status)
        self.end_headers()

    def log_message(self, *args):
        pass


@pytest.fixture
def hook():
    _Hook.received, _Hook.status = [], 200
    server = ThreadingHTTPServer(("127.0.0.1", free_port()), _Hook)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield server
    server.shutdown()
    server.server_close()


def test_webhook_posts_json_signed_with_hmac_sha256(hook):
    url = f"http://127.0.0.1:{hook.server_port}/hook"
    result = Webhook("s3cret", 1.0, time.time).send(row("webhook"), ANA.model_copy(update={"webhook_url": url}))
    assert result.outcome == "sent"
    headers, body = _Hook.received[0]
    assert headers["X-Eldercare-Signature"] == "sha256=" + hmac.new(b"s3cret", body, hashlib.sha256).hexdigest()
    payload = json.loads(body)
    assert payload["id"] == "fall-1/0/ana/webhook" and payload["text"] == "ALARMA: Rosa en el suelo" and payload["kind"] == "fall"


@pytest.mark.parametrize("status,outcome", [(500, "retry"), (429, "retry"), (404, "failed"), (204, "sent")])
def test_webhook_answers_decide_retry_or_failure(hook, status, outcome):
    _Hook.status = status
    url = f"http://127.0.0.1:{hook.server_port}/hook"
    assert Webhook(None, 1.0, time.time).send(row("webhook"), ANA.model_copy(update={"webhook_url": url})).outcome == outcome


def test_webhook_to_a_closed_port_is_a_network_error_to_retry():
    result = Webhook(None, 0.5, time.time).send(row("webhook"), ANA.model_copy(update={"webhook_url": f"http://127.0.0.1:{free_port()}/"}))
    assert result.outcome == "retry" and result.error.startswith("network error")
