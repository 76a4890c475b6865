"""A notify service under test: the real service (in a thread or as an `eldercare notify` process),
a real router, the fake Twilio, a stand-in for the alarm service's ack endpoint, and a bus
publisher for alarm events."""
from __future__ import annotations

import time
from types import SimpleNamespace

import httpx
from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from helpers.inproc import ServerThread, wait_until
from helpers.procs import free_port
from services.common import keys
from services.common.schema import AlarmEvent

from .conftest import site_data

API_TOKEN = "test-api-token-0123456789abcdefghij"
STATES: dict[str, str] = {}  # alarm id -> its state as the stand-in alarm service has it (what Publisher.publish said)


class AlarmApiStub:
    """Stands in for the alarm service's ``POST /alarms/{id}/ack`` (records each acknowledgement and its
    bearer token), ``GET /alarms/{id}`` (the states in ``STATES``) and ``GET /alarms`` (``confirmed``)."""

    def __init__(self):
        STATES.clear()
        self.acks: list[SimpleNamespace] = []
        self.gets: list[SimpleNamespace] = []
        self.confirmed: list[dict] = []  # what GET /alarms?state=confirmed lists (notify's catch-up)
        app = FastAPI()

        @app.get("/alarms")
        async def listing(state: str | None = None, limit: int = 200):
            return [row for row in self.confirmed if state in (None, row["state"])][:limit]

        @app.post("/alarms/{alarm_id}/ack")
        async def ack(alarm_id: str, request: Request):
            self.acks.append(SimpleNamespace(alarm_id=alarm_id, authorization=request.headers.get("Authorization"), body=await request.json()))
            return {"alarm_id": alarm_id, "state": "acknowledged"}

        @app.get("/alarms/{alarm_id}")
        async def get(alarm_id: str, request: Request):
            self.gets.append(SimpleNamespace(alarm_id=alarm_id, authorization=request.headers.get("Authorization")))
            if alarm_id not in STATES:
                return JSONResponse({"detail": f"no alarm {alarm_id}"}, status_code=404)
            return {"alarm_id": alarm_id, "state": STATES[alarm_id]}

        self.server = ServerThread(SimpleNamespace(app=app, port=free_port()))
        self.url = self.server.url

    def __enter__(self):
        self.server.__enter__()
        return self

    def __exit__(self, *exc):
        self.server.__exit__(*exc)


def secrets_env(monkeypatch, fake) -> None:
    monkeypatch.setenv("ELDERCARE_TWILIO_ACCOUNT_SID", fake.account_sid)
    monkeypatch.setenv("ELDERCARE_TWILIO_AUTH_TOKEN", fake.auth_token)
    monkeypatch.setenv("ELDERCARE_API_TOKEN", API_TOKEN)


def notify_site(tmp_path, router, fake, alarm_api, port: int, escalation: dict | None = None, **notify) -> dict:
    data = site_data(tmp_path, twilio_base_url=fake.url, public_base_url=f"http://127.0.0.1:{port}",
                     alarm_api_url=alarm_api.url, **notify)
    data["bus"] = router.bus_section()
    data["services"]["notify"] = {"host": "127.0.0.1", "port": port}
    if escalation:
        data["escalation"].update(escalation)
    return data


class Publisher:
    """Publishes alarm events as the alarm service would (as its bus user, ``alarm``)."""

    def __init__(self, router, site: str = "grandma-flat"):
        self.site = site
        self.bus = router.owners()

    def publish(self, ev: AlarmEvent) -> None:
        """Publish as the alarm service would: the stand-in's REST API then has the same state."""
        STATES[ev.alarm_id] = ev.state
        assert self.bus.publish(keys.alarm(self.site, ev.room, ev.alarm_id), ev)

    def forge(self, ev: AlarmEvent, key: str | None = None) -> None:
        """Publish what the alarm service never said (its REST API keeps its own state)."""
        assert self.bus.publish(key or keys.alarm(self.site, ev.room, ev.alarm_id), ev)

    def publish_until(self, ev: AlarmEvent, predicate, timeout: float = 15.0):
        """Publish (again every half second: events are idempotent) until ``predicate()`` holds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.publish(ev)
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                value = predicate()
                if value:
                    return value
                time.sleep(0.02)
        raise AssertionError(f"{ev.state} event for {ev.alarm_id} had no effect within {timeout} s")

    def close(self) -> None:
        self.bus.close()


def wait_subscribed(url: str, site: str = "grandma-flat", timeout: float = 20.0) -> None:
    """Until the service is ready and subscribed to the alarm events."""
    key = keys.all_alarms(site)

    def ok():
        try:
            st = httpx.get(url + "/status", timeout=2).json()
        except httpx.HTTPError:
            return False
        return st["ready"] and key in st["bus"]["subscriptions"]
    wait_until(ok, timeout=timeout)


def notifications(url: str, alarm: str) -> list[dict]:
    return httpx.get(url + "/notifications", params={"alarm": alarm}, timeout=5).json()["notifications"]
