"""HTTP that cannot be knocked over: Host allow-list, body caps before parsing, the token before the
body, tokens compared as bytes, notify's public surface limited to Twilio and the map links."""
from __future__ import annotations

import asyncio
import concurrent.futures
import socket
import time

import httpx
import pytest

from alarm.streams import Person, fall, stream
from helpers.fake_twilio import twilio_signature
from helpers.inproc import ServerThread, wait_until
from helpers.procs import wait_port
from services.alarm.service import AlarmService
from services.common.config import load_site
from services.notify.service import NotifyService

from .conftest import TOKEN, Proc, service_site


@pytest.fixture
def site(tmp_path, router, service_env):
    return load_site(service_site(tmp_path, router, http={"allowed_hosts": ["grandma.lan"], "max_body_bytes": 4096}))


@pytest.fixture
def alarm(site):
    with ServerThread(AlarmService(site)) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        yield srv


def raw(port: int, head: bytes, body: bytes = b"") -> tuple[int, bytes]:
    """Send bytes, read the answer's status line (and the rest): what a hostile client does."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(head + body)
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    return int(data.split(b" ", 2)[1]), data


def test_a_foreign_host_name_is_refused_on_every_route_and_the_box_s_names_are_not(alarm, site):
    for path in ("/alarms", "/dashboard/state", "/status", "/"):
        r = alarm.get(path, headers={"Host": "evil.example"})
        assert r.status_code == 400 and "allowed_hosts" in r.json()["detail"], path
    with httpx.stream("GET", alarm.url + "/events", headers={"Host": "evil.example:8300"}, timeout=5) as r:
        assert r.status_code == 400
    for host in ("127.0.0.1", f"127.0.0.1:{site.services.alarm.port}", "localhost:8300", "[::1]:8300", "grandma.lan",
                 socket.gethostname(), "192.168.1.20:8300", "alarm:8300"):
        assert alarm.get("/alarms", headers={"Host": host}).status_code == 200, host
    assert alarm.get("/status").json()["http_refused"]["host"] == 5


def test_a_huge_body_without_a_token_is_413_before_it_is_read_and_a_small_bad_one_is_401_not_422(alarm, site):
    port = site.services.alarm.port
    status, _ = raw(port, b"POST /alarms/x/ack HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                          b"Content-Length: 600000000\r\n\r\n", b"{" * 1000)
    assert status == 413
    chunked = b"".join(b"%x\r\n%s\r\n" % (1000, b"x" * 1000) for _ in range(10)) + b"0\r\n\r\n"
    head = b"POST /alarms/x/ack HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n"
    assert raw(port, head + b"\r\n", chunked)[0] == 401  # no token: refused before the body is read
    status, _ = raw(port, head + f"Authorization: Bearer {TOKEN}\r\n\r\n".encode(), chunked)
    assert status == 413  # no Content-Length: counted while read, stopped at the cap
    r = alarm.post("/alarms/x/ack", content=b"{not json", headers={"Content-Type": "application/json"})
    assert r.status_code == 401
    r = alarm.post("/alarms/x/ack", content=b"{not json", headers={"Content-Type": "application/json", "Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 422
    assert alarm.get("/livez").status_code == 200


def test_tokens_with_any_characters_are_a_401_never_a_500(alarm, site):
    for token in ("é".encode(), b"wrong", TOKEN.encode() + b"x", TOKEN[:-1].encode(), b"\xff" * 40, "日本".encode()):
        status, _ = raw(site.services.alarm.port, b"POST /alarms/x/ack HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n"
                                                  b"Authorization: Bearer " + token + b"\r\n\r\n")
        assert status == 401, token
    assert alarm.post("/alarms/x/ack", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 404


def test_notify_shows_nothing_but_twilio_s_callbacks_and_signed_maps_to_the_outside(site):
    svc = NotifyService(site)

    async def ask(client_ip: str, method: str, path: str, **kw) -> httpx.Response:
        transport = httpx.ASGITransport(app=svc.app, client=(client_ip, 40000))
        async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.1") as c:
            return await c.request(method, path, **kw)

    def get(ip, path, **kw):
        return asyncio.run(ask(ip, "GET", path, **kw))

    outside = "203.0.113.7"
    for path in ("/notifications", "/status", "/docs", "/openapi.json", "/metrics"):
        assert get(outside, path).status_code == 401, path
        assert get(outside, path, headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200, path
        assert get("127.0.0.1", path).status_code == 200, path
    assert get(outside, "/livez").status_code == 200
    assert get(outside, "/maps/fall-1.png", params={"token": "é"}).status_code == 404
    assert asyncio.run(ask(outside, "POST", "/twilio/status", data={"MessageSid": "SM1"})).status_code == 403
    svc.outbox.close()


def test_a_keypad_answer_for_an_unknown_contact_or_a_closed_alarm_says_so(site, service_env):
    service_env.setenv("ELDERCARE_TWILIO_AUTH_TOKEN", "auth-token-of-the-test")
    site.notify.public_base_url = "http://127.0.0.1:9"
    svc = NotifyService(site)

    def gather(alarm, contact):
        url = f"http://127.0.0.1:9/twilio/gather?alarm={alarm}&contact={contact}&step=0"
        sig = twilio_signature("auth-token-of-the-test", url, {"Digits": "1"})

        async def post():
            transport = httpx.ASGITransport(app=svc.app, client=("203.0.113.9", 1))
            async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.1:9") as c:
                return await c.post(f"/twilio/gather?alarm={alarm}&contact={contact}&step=0", data={"Digits": "1"},
                                    headers={"X-Twilio-Signature": sig})
        return asyncio.run(post())
    r = gather("fall-unknown", "daughter")
    assert r.status_code == 200 and "already acknowledged or over" in r.text and "Thank you" not in r.text
    r = gather("fall-unknown", "stranger")
    assert "not a contact of this alarm" in r.text
    svc.outbox.close()


def rss_mb(pid: int) -> float:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def test_the_alarm_service_s_memory_stays_put_under_600_mb_posts(tmp_path, router, service_env):
    """The issue's attack, measured: 600 MB declared without a token, and 100 MB streamed with one."""
    site = load_site(service_site(tmp_path, router))
    port = site.services.alarm.port
    proc = Proc("alarm", "--site", str(tmp_path / "site.yaml"), env={"ELDERCARE_API_TOKEN": TOKEN})
    try:
        wait_port(port, 20)
        wait_until(lambda: httpx.get(f"http://127.0.0.1:{port}/readyz").status_code == 200, timeout=20)
        before = rss_mb(proc.proc.pid)
        for _ in range(3):
            assert raw(port, b"POST /alarms/x/ack HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 600000000\r\n\r\n", b"{" * 65536)[0] == 413
        with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
            s.sendall(b"POST /alarms/x/ack HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n"
                      + f"Authorization: Bearer {TOKEN}\r\n\r\n".encode())
            chunk = b"%x\r\n%s\r\n" % (1 << 20, b"{" * (1 << 20))
            try:
                for _ in range(100):
                    s.sendall(chunk)
            except OSError:
                pass  # the service answered 413 and closed the connection: it read no more
        after = rss_mb(proc.proc.pid)
        assert after - before < 30, f"RSS {before:.0f} MB -> {after:.0f} MB"
        print(f"alarm RSS {before:.0f} MB -> {after:.0f} MB")
        assert httpx.get(f"http://127.0.0.1:{port}/livez").status_code == 200
    finally:
        proc.stop()


def test_16_concurrent_acknowledgements_of_one_alarm_give_one_200_and_15_409(alarm):
    svc = alarm.service
    t0 = time.time() - 10.0
    for f in stream([Person(1, (2.5, 1.5), fall(at=1.0))], until=4.0):
        svc.observe("living", t0 + f.t, f.tracks, f.lost)
    [a] = svc.engine.open_alarms()
    with concurrent.futures.ThreadPoolExecutor(16) as pool:
        codes = list(pool.map(lambda i: alarm.post(f"/alarms/{a.alarm_id}/ack", json={"by": f"c{i}"},
                                                   headers={"Authorization": f"Bearer {TOKEN}"}).status_code, range(16)))
    assert sorted(codes) == [200] + [409] * 15
    states = [c["state"] for c in alarm.get(f"/alarms/{a.alarm_id}").json()["history"]]
    assert states.count("acknowledged") == 1 and states[-1] == "acknowledged"
