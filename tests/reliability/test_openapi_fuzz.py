"""schemathesis against each service's OpenAPI (the running service over HTTP on 127.0.0.1):
whatever the parameters and bodies, with or without the token, no answer is a 5xx."""
from __future__ import annotations

import os

import httpx
import pytest
import schemathesis
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers.inproc import ServerThread, wait_until
from helpers.procs import free_port
from services.alarm.service import AlarmService
from services.capture.service import CaptureService
from services.common.config import load_site
from services.notify.service import NotifyService
from services.tracker.service import TrackerService

from .conftest import TOKEN, service_site

EXAMPLES = int(os.environ.get("ELDERCARE_FUZZ_EXAMPLES", "25"))
ENDLESS = {("GET", "/events")}  # the SSE stream: fuzzed by hand below (it ends only after max_stream_s)


@pytest.fixture
def services(tmp_path, router, service_env):
    site_path = service_site(tmp_path, router)
    data = yaml.safe_load(site_path.read_text())
    for room in data["rooms"]:
        for cam in room["cameras"]:
            cam["source"] = str(tmp_path / "no-such-video.mp4")  # offline, and no traffic to the example's addresses
    site_path.write_text(yaml.safe_dump(data))
    site = load_site(site_path)
    svcs = {"alarm": AlarmService(site), "notify": NotifyService(site), "tracker": TrackerService(site, "living", port=free_port()),
            "capture": CaptureService(site, "living", "cam1", port=free_port())}
    servers = {name: ServerThread(s) for name, s in svcs.items()}
    for srv in servers.values():
        srv.__enter__()
    try:
        yield servers
    finally:
        for srv in servers.values():
            srv.__exit__(None, None, None)


def operations(url: str):
    spec = httpx.get(url + "/openapi.json", timeout=5).json()
    schema = schemathesis.openapi.from_dict(spec)
    for result in schema.get_all_operations():
        op = result.ok()
        if (op.method.upper(), op.path) not in ENDLESS:
            yield op


@pytest.mark.parametrize("name", ["alarm", "notify", "tracker", "capture"])
def test_no_request_the_openapi_allows_gets_a_5xx(services, name):
    srv = services[name]
    wait_until(lambda: srv.get("/livez").status_code == 200)
    ops = list(operations(srv.url))
    assert len(ops) >= 4
    seen = {}
    for op in ops:
        @settings(max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck))
        @given(case=op.as_strategy(), token=st.sampled_from([TOKEN, None, "wrong", "é"]))
        def call(case, token):
            headers = {"Authorization": f"Bearer {token}"} if token else {}
            r = case.call(base_url=srv.url, headers=headers, timeout=10)
            seen.setdefault(f"{op.method.upper()} {op.path}", set()).add(r.status_code)
            assert r.status_code < 500 or r.status_code == 503 and op.path == "/readyz", \
                f"{case.method} {case.formatted_path} {case.query} {case.body!r}: {r.status_code} {r.text[:300]}"
        call()
    assert len(seen) == len(ops), seen
    print(name, {k: sorted(v) for k, v in seen.items()})


def test_the_event_stream_answers_odd_requests_without_a_5xx(services):
    srv = services["alarm"]
    for params in ({}, {"x": "é" * 1000}, {"since": "-1"}):
        with httpx.stream("GET", srv.url + "/events", params=params, timeout=5) as r:
            assert r.status_code == 200
            assert next(r.iter_lines()).startswith("retry:")
