"""REST: history queries, acknowledge / resolve behind the bearer token, OpenAPI."""
import time

import pytest

from helpers.inproc import ServerThread, wait_until
from services.alarm.service import AlarmService
from services.common.config import load_site

from .streams import Person, fall, stream

TOKEN = "correct horse battery staple, stapled"


@pytest.fixture
def service(write_site, tmp_path, monkeypatch):
    monkeypatch.setenv("ELDERCARE_API_TOKEN", TOKEN)
    monkeypatch.setenv("ELDERCARE_SECRETS_DIR", str(tmp_path / "no-secrets"))
    svc = AlarmService(load_site(write_site()))
    with ServerThread(svc) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        yield svc, srv


def raise_fall(svc: AlarmService) -> str:
    """A person falls in the living room, now: returns the id of the suspected alarm."""
    t0 = time.time() - 10.0
    for f in stream([Person(1, (2.5, 1.5), fall(at=1.0))], until=4.0):
        svc.observe("living", t0 + f.t, f.tracks, f.lost)
    [alarm] = svc.engine.open_alarms()
    return alarm.alarm_id


def auth(token=TOKEN):
    return {"Authorization": f"Bearer {token}"}


def test_alarms_are_listed_filtered_and_shown_with_their_history(service, events):
    svc, srv = service
    aid = raise_fall(svc)
    [listed] = srv.get("/alarms").json()
    assert listed["alarm_id"] == aid and listed["state"] == "suspected" and listed["kind"] == "fall" and listed["room"] == "living"
    assert listed["track_id"] == 1 and listed["z"] < 0.45
    assert srv.get("/alarms", params={"state": "confirmed"}).json() == []
    assert len(srv.get("/alarms", params={"room": "living", "state": "suspected", "kind": "fall"}).json()) == 1
    assert srv.get("/alarms", params={"room": "bedroom"}).json() == []
    assert srv.get("/alarms", params={"since": time.time() + 60}).json() == []
    assert len(srv.get("/alarms", params={"since": "2020-01-01T00:00:00+00:00"}).json()) == 1
    detail = srv.get(f"/alarms/{aid}").json()
    assert [h["state"] for h in detail["history"]] == ["suspected"]
    wait_until(lambda: events.of("suspected", aid))


def test_bad_filters_are_422_with_what_is_wrong(service):
    _, srv = service
    r = srv.get("/alarms", params={"since": "yesterday"})
    assert r.status_code == 422 and "since: 'yesterday' is neither epoch seconds nor an ISO 8601 time" in r.json()["detail"]
    r = srv.get("/alarms", params={"room": "attic"})
    assert r.status_code == 422 and "no room 'attic'" in r.json()["detail"]
    assert srv.get("/alarms", params={"state": "sleeping"}).status_code == 422
    assert srv.get("/alarms/nope").status_code == 404


@pytest.mark.parametrize("headers", [{}, auth("wrong"), {"Authorization": f"Basic {TOKEN}"}, {"Authorization": "Bearer"}])
def test_ack_and_resolve_without_the_right_token_are_401_and_change_nothing(service, events, headers):
    svc, srv = service
    aid = raise_fall(svc)
    wait_until(lambda: events.of("suspected", aid))
    published = svc.bus.published_total
    for action in ("ack", "resolve"):
        r = srv.post(f"/alarms/{aid}/{action}", headers=headers, json={"by": "mallory"})
        assert r.status_code == 401, r.text
        assert r.headers["www-authenticate"] == "Bearer"
    detail = srv.get(f"/alarms/{aid}").json()
    assert detail["state"] == "suspected" and len(detail["history"]) == 1
    assert [a.state for a in svc.engine.open_alarms()] == ["suspected"]
    time.sleep(0.3)
    assert [e.state for e in events.of(alarm_id=aid)] == ["suspected"]
    assert svc.changes["acknowledged"] == svc.changes["resolved"] == 0
    assert svc.bus.published_total - published <= 1  # at most a status message, never an alarm


def test_ack_then_resolve_with_the_token(service, events):
    svc, srv = service
    aid = raise_fall(svc)
    r = srv.post(f"/alarms/{aid}/ack", headers=auth(), json={"by": "ana"})
    assert r.status_code == 200, r.text
    assert r.json()["state"] == "acknowledged" and r.json()["by"] == "ana"
    assert srv.post(f"/alarms/{aid}/ack", headers=auth()).status_code == 409
    r = srv.post(f"/alarms/{aid}/resolve", headers=auth())
    assert r.status_code == 200 and r.json()["state"] == "resolved" and r.json()["by"] == "api"
    assert [h["state"] for h in r.json()["history"]] == ["suspected", "acknowledged", "resolved"]
    r = srv.post(f"/alarms/{aid}/resolve", headers=auth())
    assert r.status_code == 409 and "closed" in r.json()["detail"]
    assert srv.post("/alarms/nope/ack", headers=auth()).status_code == 404
    wait_until(lambda: [e.state for e in events.of(alarm_id=aid)] == ["suspected", "acknowledged", "resolved"])
    assert svc.engine.open_alarms() == []


def test_without_a_configured_token_posts_are_503_and_readyz_says_so(service, monkeypatch):
    svc, srv = service
    aid = raise_fall(svc)
    monkeypatch.delenv("ELDERCARE_API_TOKEN")
    r = srv.post(f"/alarms/{aid}/ack", headers=auth())
    assert r.status_code == 503 and "no API token is configured" in r.json()["detail"]
    ready = srv.get("/readyz")
    assert ready.status_code == 200
    assert ready.json()["api_token"].startswith("not configured")
    assert srv.get(f"/alarms/{aid}").json()["state"] == "suspected"


def test_openapi_documents_the_alarm_endpoints_and_the_bearer_scheme(service):
    _, srv = service
    spec = srv.get("/openapi.json").json()
    assert {"/alarms", "/alarms/{alarm_id}", "/alarms/{alarm_id}/ack", "/alarms/{alarm_id}/resolve", "/readyz"} <= set(spec["paths"])
    assert spec["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"
    ack = spec["paths"]["/alarms/{alarm_id}/ack"]["post"]
    assert {"200", "401", "404", "409", "503"} <= set(ack["responses"])
    assert spec["components"]["schemas"]["AlarmOut"]["properties"]["started"]["description"]
