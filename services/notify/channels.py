"""Channels: how one outbox row reaches a person (or the alarm service).

Each channel's ``send(row, contact)`` makes one attempt and says what happened as a
:class:`Result`: ``sent``, ``retry`` (429, 5xx, network errors: the outbox backs off),
``failed`` (permanent, e.g. Twilio 21211 invalid number: escalated past) or ``dry-run``.
SMS and calls use the real twilio client; with ``twilio_base_url`` its requests go to another
base URL (the tests' fake Twilio). Credentials are passed in and never logged.
"""
from __future__ import annotations

import hashlib
import hmac
import json
import logging
import threading
import urllib.error
import urllib.request
from dataclasses import dataclass
from email.utils import parsedate_to_datetime
from typing import Any
from urllib.parse import urlencode

import requests
from twilio.base.exceptions import TwilioException, TwilioRestException
from twilio.http.http_client import TwilioHttpClient
from twilio.rest import Client
from twilio.twiml.voice_response import VoiceResponse

from services.common.config.notify import Contact, NotifyConfig

from .outbox import Row
from .texts import Texts

log = logging.getLogger(__name__)
TWILIO_API = "https://api.twilio.com"
SIGNATURE_HEADER = "X-Eldercare-Signature"


@dataclass
class Result:
    outcome: str  # sent | retry | failed | dry-run
    provider_id: str | None = None
    delivery: str | None = None  # the provider's first status (queued, …)
    error: str | None = None
    code: int | None = None
    retry_after: float | None = None
    in_doubt: bool = False  # the request went out but no answer came: it may have been accepted


def retry_after(value: str | None, now: float) -> float | None:
    """Seconds from a Retry-After header (delta seconds or an HTTP date)."""
    if not value:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        return max(0.0, parsedate_to_datetime(value).timestamp() - now)
    except (TypeError, ValueError):
        return None


def classify_http(status: int, headers: Any, body: str, now: float) -> Result:
    """A non-2xx answer: 429 and 5xx are retried (honouring Retry-After), other 4xx are permanent."""
    code = None
    try:
        parsed = json.loads(body)
        code = parsed.get("code") if isinstance(parsed, dict) else None
        message = parsed.get("message", body) if isinstance(parsed, dict) else body
    except (ValueError, TypeError):
        message = body
    error = f"HTTP {status}: {str(message)[:200]}"
    if status == 429 or status >= 500:
        return Result("retry", error=error, code=code, retry_after=retry_after(headers.get("Retry-After") if headers else None, now))
    if status in (401, 403):  # our credentials: an operator can fix it, so keep trying
        return Result("retry", error=error + " (check the credentials)", code=code)
    return Result("failed", error=error, code=code)


class BaseUrlHttpClient(TwilioHttpClient):
    """The twilio library's own HTTP client, sent to another base URL; remembers the last
    response of each thread so the caller can read Retry-After."""

    def __init__(self, base_url: str | None, timeout: float):
        super().__init__(timeout=timeout)
        self.base_url = base_url.rstrip("/") if base_url else None
        self._local = threading.local()

    def request(self, method, url, *args, **kwargs):
        if self.base_url and url.startswith(TWILIO_API):
            url = self.base_url + url[len(TWILIO_API):]
        self._local.response = None
        response = super().request(method, url, *args, **kwargs)
        self._local.response = response
        return response

    def last_headers(self):
        """Headers of this thread's last response (case-insensitive, as requests gives them)."""
        r = getattr(self._local, "response", None)
        return r.headers if r is not None and r.headers is not None else {}


class Twilio:
    """SMS and voice calls through the real twilio client (one client per sender thread)."""

    def __init__(self, cfg: NotifyConfig, account_sid: str | None, auth_token: str | None, texts: Texts, clock):
        self.cfg, self.texts, self.clock = cfg, texts, clock
        self._sid, self._token = account_sid, auth_token
        self.dry_run = cfg.dry_run or not (account_sid and auth_token and cfg.twilio_from)
        self._local = threading.local()

    def dry_run_reason(self) -> str | None:
        if not self.dry_run:
            return None
        if self.cfg.dry_run:
            return "dry-run: notify.dry_run is set; SMS and calls are only logged"
        missing = [n for n, v in (("twilio_account_sid", self._sid), ("twilio_auth_token", self._token), ("notify.twilio_from", self.cfg.twilio_from)) if not v]
        return f"dry-run: no Twilio credentials ({', '.join(missing)} not set); SMS and calls are only logged"

    def _client(self) -> tuple[Client, BaseUrlHttpClient]:
        if getattr(self._local, "client", None) is None:
            http = BaseUrlHttpClient(self.cfg.twilio_base_url, self.cfg.request_timeout_s)
            self._local.http = http
            self._local.client = Client(self._sid, self._token, http_client=http)
        return self._local.client, self._local.http

    def _attempt(self, what: str, create) -> Result:
        client, http = self._client()
        try:
            instance = create(client)
        except TwilioRestException as exc:
            return classify_http(exc.status, http.last_headers(), json.dumps({"code": exc.code, "message": exc.msg}), self.clock())
        except requests.ReadTimeout:
            return Result("retry", error=f"{what}: network error: ReadTimeout (no answer; Twilio may have accepted it)", in_doubt=True)
        except requests.RequestException as exc:
            return Result("retry", error=f"{what}: network error: {type(exc).__name__}")
        except TwilioException as exc:
            return Result("retry", error=f"{what}: {exc}")
        return Result("sent", provider_id=instance.sid, delivery=instance.status)

    def _callback(self, path: str, **query: str) -> str | None:
        if not self.cfg.public_base_url:
            return None
        q = f"?{urlencode(query)}" if query else ""
        return f"{self.cfg.public_base_url.rstrip('/')}{path}{q}"

    def sms(self, row: Row, contact: Contact, media_url: str | None = None) -> Result:
        if self.dry_run:
            log.warning("DRY-RUN sms to %s (%s/%s): %s", contact.id, row.alarm_id, row.step, row.text)
            return Result("dry-run")
        return self._attempt("sms", lambda c: c.messages.create(
            to=contact.phone, from_=self.cfg.twilio_from, body=row.text,
            status_callback=self._callback("/twilio/status") or None, media_url=[media_url] if media_url else None))

    def twiml(self, row: Row) -> str:
        """Spoken message, repeated, inside a keypad Gather: "press 1 to acknowledge"."""
        lang = row.language
        voice = self.texts.template(lang, "voice")
        response = VoiceResponse()
        action = self._callback("/twilio/gather", alarm=row.alarm_id, contact=row.contact, step=row.step)
        target = response.gather(num_digits=1, action=action, method="POST", timeout=self.cfg.gather_timeout_s) if action else response
        for _ in range(self.cfg.call_repeats):
            target.say(row.text, language=voice)
            target.pause(length=1)
        if action:
            target.say(self.texts.template(lang, "call_prompt"), language=voice)
        return str(response)

    def call(self, row: Row, contact: Contact) -> Result:
        if self.dry_run:
            log.warning("DRY-RUN call to %s (%s/%s): %s", contact.id, row.alarm_id, row.step, row.text)
            return Result("dry-run")
        callback = self._callback("/twilio/status")
        return self._attempt("call", lambda c: c.calls.create(
            to=contact.phone, from_=self.cfg.twilio_from, twiml=self.twiml(row), status_callback=callback or None,
            status_callback_event=["initiated", "ringing", "answered", "completed"] if callback else None))

    def find_sent(self, row: Row, contact: Contact, since: float) -> str | None | bool:
        """After a crash mid-send: the sid of this row's message/call if Twilio has it, None if
        not, False if Twilio cannot be asked now."""
        client, _ = self._client()
        try:
            if row.channel == "sms":
                items = client.messages.list(to=contact.phone, from_=self.cfg.twilio_from, limit=20)
                match = [m for m in items if m.body == row.text]
            else:
                items = client.calls.list(to=contact.phone, from_=self.cfg.twilio_from, limit=20)
                match = list(items)
        except (TwilioException, requests.RequestException) as exc:
            log.warning("cannot ask Twilio about in-flight row %d: %s", row.id, type(exc).__name__)
            return False
        for item in match:
            created = item.date_created.timestamp() if item.date_created else None
            if created is None or created >= since - 2.0:
                return item.sid
        return None


def post_json(url: str, payload: dict, headers: dict[str, str], timeout: float, clock) -> Result:
    """POST JSON; 2xx sent, 429/5xx/network retried, other 4xx failed."""
    body = json.dumps(payload, separators=(",", ":"), sort_keys=True).encode()
    req = urllib.request.Request(url, data=body, method="POST", headers={"Content-Type": "application/json", **headers})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            return Result("sent", delivery=str(resp.status))
    except urllib.error.HTTPError as exc:
        text = exc.read().decode("utf-8", "replace")
        return classify_http(exc.code, exc.headers, text, clock())
    except (urllib.error.URLError, OSError) as exc:
        return Result("retry", error=f"network error: {getattr(exc, 'reason', exc)}")


def sign(secret: str, body: bytes) -> str:
    return "sha256=" + hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


def webhook_payload(row: Row) -> dict:
    return {"id": f"{row.alarm_id}/{row.step}/{row.contact}/{row.channel}", "alarm_id": row.alarm_id, "step": row.step,
            "contact": row.contact, "purpose": row.purpose, "kind": row.data.get("kind"), "room": row.data.get("room"),
            "text": row.text, "created": row.created}


class Webhook:
    """JSON POST, signed ``X-Eldercare-Signature: sha256=<hex HMAC of the body>`` when a secret is set.
    ``id`` is the notification's unique key: receivers can drop repeats with it."""

    def __init__(self, secret: str | None, timeout: float, clock):
        self.secret, self.timeout, self.clock = secret, timeout, clock

    def send(self, row: Row, contact: Contact) -> Result:
        payload = webhook_payload(row)
        body = json.dumps(payload, separators=(",", ":"), sort_keys=True).encode()
        headers = {SIGNATURE_HEADER: sign(self.secret, body)} if self.secret else {}
        return post_json(contact.webhook_url or "", payload, headers, self.timeout, self.clock)


class Console:
    """The demo channel: one log line per notification."""

    def send(self, row: Row, contact: Contact) -> Result:
        log.warning("NOTIFY %s [%s %s/%s]: %s", contact.name, row.purpose, row.alarm_id, row.step, row.text)
        return Result("sent")


class AlarmApi:
    """Acknowledges an alarm through the alarm service: ``POST {url}/alarms/{id}/ack``."""

    def __init__(self, base_url: str, token: str | None, timeout: float, clock):
        self.base_url, self.token, self.timeout, self.clock = base_url.rstrip("/"), token, timeout, clock

    def send(self, row: Row, contact: Contact) -> Result:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        result = post_json(f"{self.base_url}/alarms/{row.alarm_id}/ack", {"by": contact.id, "via": "keypad"}, headers, self.timeout, self.clock)
        if result.outcome == "failed" and result.error and result.error.startswith("HTTP 409"):
            return Result("sent", delivery="already acknowledged")  # acknowledged or closed already: nothing left to do
        return result
