"""A faithful fake of Twilio's REST API (2010-04-01 Messages and Calls) on 127.0.0.1.

The real twilio client talks to it (``notify.twilio_base_url``). It answers with Twilio's JSON
bodies (``SM…``/``CA…`` sids, status ``queued``, RFC 2822 dates) and Twilio's error bodies
(``{"code", "message", "more_info", "status"}``), checks HTTP basic auth, records every
request, and afterwards sends the status callbacks Twilio would send, signed the way Twilio
signs them (``X-Twilio-Signature``: base64 HMAC-SHA1 of the URL plus the sorted form
parameters, keyed with the auth token). A call to a number in ``answer`` is answered: the
fake reads the call's TwiML, and when it holds a ``<Gather action=…>`` it posts the digits as
Twilio does.

Scripted trouble, consumed in order by matching requests::

    fake.script("Messages", status=500, times=2)           # two 500s, then normal service
    fake.script("Calls", status=429, retry_after=1)        # Too Many Requests with Retry-After
    fake.script("Messages", delay=3.0)                     # no answer for 3 s (client timeout)
    fake.invalid.add("+34600999999")                       # 400 code 21211 for this number
"""
from __future__ import annotations

import asyncio
import base64
import hashlib
import hmac
import queue
import secrets
import threading
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from email.utils import format_datetime
from datetime import datetime, timezone
from urllib.parse import parse_qsl

from types import SimpleNamespace

import httpx
from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from .inproc import ServerThread
from .procs import free_port

API = "2010-04-01"
ERRORS = {
    20003: (401, "Authenticate"),
    20404: (404, "The requested resource was not found"),
    20429: (429, "Too Many Requests"),
    20500: (500, "Internal Server Error"),
    21211: (400, "The 'To' number {to} is not a valid phone number."),
    21602: (400, "Message body is required."),
    21604: (400, "A 'To' phone number is required."),
    21205: (400, "Url parameter is required."),
}


def twilio_signature(auth_token: str, url: str, params: dict[str, str]) -> str:
    """Twilio's request signature: HMAC-SHA1 over the URL followed by each sorted key and its value."""
    data = url + "".join(k + params[k] for k in sorted(params))
    return base64.b64encode(hmac.new(auth_token.encode(), data.encode(), hashlib.sha1).digest()).decode()


def error_body(code: int, **fmt: str) -> tuple[int, dict]:
    status, message = ERRORS[code]
    return status, {"code": code, "message": message.format(**fmt), "more_info": f"https://www.twilio.com/docs/errors/{code}", "status": status}


def rfc2822(t: float) -> str:
    return format_datetime(datetime.fromtimestamp(t, timezone.utc))


@dataclass
class Trouble:
    resource: str | None  # "Messages", "Calls" or None for both
    status: int | None = None  # 429, 500, 503 …
    delay: float | None = None  # seconds without an answer (a client timeout)
    retry_after: float | None = None
    times: int = 1
    accept: bool = False  # with delay: the message/call is created at once, the answer comes late


@dataclass
class Recorded:
    t: float
    method: str
    resource: str
    params: dict[str, str]
    status: int
    sid: str | None = None


@dataclass
class Callback:
    url: str
    params: dict[str, str]
    status: int
    body: str = ""


@dataclass
class FakeTwilio:
    account_sid: str = field(default_factory=lambda: "AC" + secrets.token_hex(16))
    auth_token: str = field(default_factory=lambda: secrets.token_hex(16))
    port: int = field(default_factory=free_port)
    callback_delay_s: float = 0.05
    host: str = "127.0.0.1"  # tests/docker: the gateway of a Docker network it created, for the containers

    def __post_init__(self):
        self.requests: list[Recorded] = []
        self.messages: dict[str, dict] = {}
        self.calls: dict[str, dict] = {}
        self.callbacks: list[Callback] = []
        self.invalid: set[str] = set()
        self.answer: dict[str, str | None] = {}  # number -> digits pressed when the call is answered
        self.undelivered: set[str] = set()  # numbers whose SMS end as 'undelivered' (code 30003)
        self._trouble: list[Trouble] = []
        self._lock = threading.Lock()
        self._jobs: queue.Queue = queue.Queue()
        self.app = self._make_app()
        self.server = ServerThread(SimpleNamespace(app=self.app, port=self.port), self.host)
        self.url = self.server.url

    # ------------------------------------------------------------ control
    def script(self, resource: str | None = None, *, status: int | None = None, delay: float | None = None,
               retry_after: float | None = None, times: int = 1, accept: bool = False) -> None:
        with self._lock:
            self._trouble.append(Trouble(resource, status, delay, retry_after, times, accept))

    def created(self, resource: str | None = None, to: str | None = None) -> list[Recorded]:
        """Requests that created a message or call (2xx)."""
        return [r for r in self.requests if r.method == "POST" and r.status == 201
                and (resource is None or r.resource == resource) and (to is None or r.params.get("To") == to)]

    def posts(self, resource: str | None = None) -> list[Recorded]:
        return [r for r in self.requests if r.method == "POST" and (resource is None or r.resource == resource)]

    def _take_trouble(self, resource: str) -> Trouble | None:
        with self._lock:
            for tr in self._trouble:
                if tr.resource in (None, resource):
                    tr.times -= 1
                    if tr.times <= 0:
                        self._trouble.remove(tr)
                    return tr
        return None

    # ------------------------------------------------------------ lifecycle
    def __enter__(self) -> "FakeTwilio":
        self._worker = threading.Thread(target=self._run_jobs, daemon=True)
        self._worker.start()
        self.server.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._jobs.put(None)
        self.server.__exit__(*exc)

    # ------------------------------------------------------------ callbacks
    def post_signed(self, url: str, params: dict[str, str]) -> Callback:
        headers = {"X-Twilio-Signature": twilio_signature(self.auth_token, url, params)}
        try:
            r = httpx.post(url, data=params, headers=headers, timeout=5)
            cb = Callback(url, params, r.status_code, r.text)
        except httpx.HTTPError as exc:
            cb = Callback(url, params, 0, f"{type(exc).__name__}")
        self.callbacks.append(cb)
        return cb

    def _run_jobs(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            time.sleep(self.callback_delay_s)
            try:
                job()
            except Exception as exc:  # a broken callback target is the test's business; keep going
                self.callbacks.append(Callback("?", {}, 0, repr(exc)))

    def _message_lifecycle(self, msg: dict, callback: str | None) -> None:
        final = "undelivered" if msg["to"] in self.undelivered else "delivered"
        for status in ("sent", final):
            msg["status"] = status
            if status == "sent":
                msg["date_sent"] = rfc2822(time.time())
            if callback:
                params = {"AccountSid": self.account_sid, "From": msg["from"], "To": msg["to"], "MessageSid": msg["sid"],
                          "SmsSid": msg["sid"], "MessageStatus": status, "SmsStatus": status, "ApiVersion": API}
                if status == "undelivered":
                    params["ErrorCode"] = "30003"
                self.post_signed(callback, params)

    def press(self, call_sid: str, digits: str) -> Callback | None:
        """The callee presses digits: post them to the call's Gather action, as Twilio does."""
        call = self.calls[call_sid]
        root = ET.fromstring(call["_twiml"])
        gather = root.find("Gather")
        if gather is None or not gather.get("action"):
            return None
        params = {"AccountSid": self.account_sid, "CallSid": call_sid, "From": call["from"], "To": call["to"],
                  "CallStatus": "in-progress", "Direction": "outbound-api", "Digits": digits, "FinishedOnKey": "", "ApiVersion": API}
        return self.post_signed(gather.get("action"), params)

    def _call_lifecycle(self, call: dict, callback: str | None, events: list[str]) -> None:
        def status(state: str, event: str) -> None:
            call["status"] = state
            if callback and event in events:
                self.post_signed(callback, {"AccountSid": self.account_sid, "CallSid": call["sid"], "From": call["from"], "To": call["to"],
                                            "CallStatus": state, "Direction": "outbound-api", "ApiVersion": API})
        status("initiated", "initiated")
        status("ringing", "ringing")
        if call["to"] not in self.answer:
            status("no-answer", "completed")
            return
        call["start_time"] = rfc2822(time.time())
        status("in-progress", "answered")
        digits = self.answer[call["to"]]
        if digits is not None:
            self.press(call["sid"], digits)
        call["duration"] = "12"
        status("completed", "completed")

    # ------------------------------------------------------------ REST
    def _resource(self, kind: str, params: dict[str, str], now: float) -> dict:
        prefix = "SM" if kind == "Messages" else "CA"
        sid = prefix + secrets.token_hex(16)
        base = {"account_sid": self.account_sid, "api_version": API, "date_created": rfc2822(now), "date_updated": rfc2822(now),
                "direction": "outbound-api", "from": params.get("From"), "to": params["To"], "price": None, "price_unit": "USD",
                "sid": sid, "status": "queued", "uri": f"/{API}/Accounts/{self.account_sid}/{kind}/{sid}.json"}
        if kind == "Messages":
            media = [v for k, v in params.items() if k == "MediaUrl"]
            return {**base, "body": params.get("Body", ""), "date_sent": None, "error_code": None, "error_message": None,
                    "messaging_service_sid": None, "num_media": str(len(media)), "num_segments": "1",
                    "subresource_uris": {"media": f"/{API}/Accounts/{self.account_sid}/Messages/{sid}/Media.json"}}
        return {**base, "annotation": None, "answered_by": None, "caller_name": None, "duration": None, "end_time": None,
                "forwarded_from": None, "from_formatted": params.get("From"), "group_sid": None, "parent_call_sid": None,
                "phone_number_sid": "PN" + secrets.token_hex(16), "queue_time": "0", "start_time": None,
                "to_formatted": params["To"], "trunk_sid": None,
                "subresource_uris": {"notifications": f"/{API}/Accounts/{self.account_sid}/Calls/{sid}/Notifications.json"}}

    def _accept(self, kind: str, params: dict, pairs: list, now: float, answer):
        """Validate a create request as Twilio does; create the message or call and answer 201."""
        to = params.get("To")
        if not to:
            return answer(*error_body(21604))
        if to in self.invalid or not (to.startswith("+") and to[1:].isdigit()):
            return answer(*error_body(21211, to=to))
        if kind == "Messages" and not params.get("Body") and "MediaUrl" not in params:
            return answer(*error_body(21602))
        if kind == "Calls" and not (params.get("Twiml") or params.get("Url")):
            return answer(*error_body(21205))
        resource = self._resource(kind, params, now)
        callback = params.get("StatusCallback")
        if kind == "Messages":
            self.messages[resource["sid"]] = resource
            self._jobs.put(lambda: self._message_lifecycle(resource, callback))
        else:
            resource["_twiml"] = params.get("Twiml", "<Response/>")
            self.calls[resource["sid"]] = resource
            events = [v for k, v in pairs if k == "StatusCallbackEvent"] or ["completed"]
            self._jobs.put(lambda: self._call_lifecycle(resource, callback, events))
        public = {k: v for k, v in resource.items() if not k.startswith("_")}
        return answer(201, public, new_sid=resource["sid"])

    def _auth_ok(self, request: Request, sid: str) -> bool:
        expected = "Basic " + base64.b64encode(f"{self.account_sid}:{self.auth_token}".encode()).decode()
        return sid == self.account_sid and hmac.compare_digest(request.headers.get("Authorization", ""), expected)

    def _make_app(self) -> FastAPI:
        app = FastAPI()

        async def create(kind: str, sid: str, request: Request):
            pairs = parse_qsl((await request.body()).decode(), keep_blank_values=True)
            params = dict(pairs)
            if any(k == "MediaUrl" for k, _ in pairs):
                params["MediaUrl"] = [v for k, v in pairs if k == "MediaUrl"][0]
            now = time.time()

            def answer(status: int, body: dict, headers: dict | None = None, new_sid: str | None = None):
                self.requests.append(Recorded(now, "POST", kind, params, status, new_sid))
                return JSONResponse(body, status_code=status, headers=headers)

            if not self._auth_ok(request, sid):
                return answer(*error_body(20003))
            trouble = self._take_trouble(kind)
            if trouble is not None and trouble.accept:
                response = self._accept(kind, params, pairs, now, answer)  # created now, answered late
                await asyncio.sleep(trouble.delay or 0.0)
                return response
            if trouble is not None:
                if trouble.delay:
                    await asyncio.sleep(trouble.delay)
                if trouble.status:
                    code = 20429 if trouble.status == 429 else 20500
                    status, body = error_body(code)
                    body["status"] = status = trouble.status
                    headers = {"Retry-After": str(int(trouble.retry_after))} if trouble.retry_after is not None else None
                    return answer(status, body, headers)
                if trouble.delay:
                    return answer(*error_body(20500))  # the client gave up long ago
            return self._accept(kind, params, pairs, now, answer)

        async def listing(kind: str, sid: str, request: Request):
            if not self._auth_ok(request, sid):
                status, body = error_body(20003)
                return JSONResponse(body, status_code=status)
            q = request.query_params
            store = self.messages if kind == "Messages" else self.calls
            items = [{k: v for k, v in r.items() if not k.startswith("_")} for r in reversed(list(store.values()))
                     if (not q.get("To") or r["to"] == q["To"]) and (not q.get("From") or r["from"] == q["From"])]
            size = int(q.get("PageSize", 50))
            self.requests.append(Recorded(time.time(), "GET", kind, dict(q), 200))
            uri = f"/{API}/Accounts/{sid}/{kind}.json"
            return JSONResponse({kind.lower(): items[:size], "end": max(0, min(size, len(items)) - 1), "first_page_uri": f"{uri}?PageSize={size}&Page=0",
                                 "next_page_uri": None, "page": 0, "page_size": size, "previous_page_uri": None, "start": 0, "uri": uri})

        def routes(kind: str) -> None:
            async def create_route(sid: str, request: Request):
                return await create(kind, sid, request)

            async def list_route(sid: str, request: Request):
                return await listing(kind, sid, request)

            app.add_api_route(f"/{API}/Accounts/{{sid}}/{kind}.json", create_route, methods=["POST"])
            app.add_api_route(f"/{API}/Accounts/{{sid}}/{kind}.json", list_route, methods=["GET"])

        routes("Messages")
        routes("Calls")
        return app
