"""The dashboard's HTTP side on the real alarm service and a real router: the page, /dashboard/state and the SSE stream."""
import signal
import threading

import httpx
import pytest

from alarm.conftest import Feeder
from alarm.streams import Person
from helpers.inproc import ServerThread, wait_until
from helpers.procs import eldercare, stop, wait_port
from services.alarm.service import AlarmService
from services.common import keys
from services.common.messages import ServiceStatus
from services.common.schema import CameraState

from .conftest import TOKEN
from .sse import EventStream

SITE = "grandma-flat"


@pytest.fixture
def server(site):
    with ServerThread(AlarmService(site)) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        yield srv


def walker(track_id: int = 3) -> Person:
    return Person(track_id, (1.0, 1.0), [(0.0, 1.15)], moves=[(0.0, 1.0, 1.0), (3.0, 3.5, 2.5)])


def test_the_stream_opens_with_layout_then_a_snapshot_then_sends_only_what_changed_at_most_5_hz(server, peer):
    with EventStream(server.url + "/events") as es:
        wait_until(lambda: es.of("room", "bedroom") and es.of("room", "living"))
        assert es.status == 200 and es.content_type.startswith("text/event-stream")
        assert es.names()[0] == "layout"
        assert {"alarms", "health"} <= set(es.names()[:5])
        [(_, first)] = es.of("room", "living")
        assert first["full"] and first["people"] == []
        feeder = Feeder(peer, [walker()], until=3.0)
        try:
            wait_until(lambda: len(es.of("room", "living")) >= 8, timeout=10)
        finally:
            feeder.close()
        updates = es.of("room", "living")[1:]
        assert all(not d["full"] for _, d in updates)
        xs = [pt[1] for _, d in updates for p in d["people"] if p["id"] == 3 for pt in p["points"]]
        assert len(xs) >= 5 and xs[-1] > xs[0] + 0.5  # walking in +x
        gaps = [b - a for (a, _), (b, _) in zip(updates, updates[1:])]
        assert min(gaps) >= 0.15, gaps  # throttled: one update per room per 0.2 s at most
        assert len(es.of("room", "bedroom")) == 1  # nothing happened there: nothing sent after the snapshot


def test_other_services_status_liveliness_and_camera_states_show_in_the_health(server, peer):
    peer.publish(keys.status(SITE, "tracker", "living"), ServiceStatus(service="tracker", instance="living", ready=False,
                                                                       reasons=["bus: no masks from cam3"], seq=1, src="tracker/living"))
    peer.publish(keys.camera_state(SITE, "living", "cam2"), CameraState(room="living", camera="cam2", state="offline",
                                                                        reason="no frames for 6 s", reconnects=2, seq=1))
    token = peer.bus("notify").session.liveliness().declare_token(keys.alive(SITE, "notify", "main"))  # notify's own token

    def health():
        h = server.get("/dashboard/state").json()["health"]
        return ({f"{s['service']}/{s['instance']}": s for s in h["services"]},
                {f"{c['room']}/{c['camera']}": c for c in h["cameras"]})

    wait_until(lambda: health()[0]["notify/main"]["health"] == "starting" and health()[0]["tracker/living"]["health"] == "not-ready")
    services, cameras = health()
    assert services["tracker/living"]["reasons"] == ["bus: no masks from cam3"]
    assert services["alarm/main"]["health"] in ("ok", "starting")  # itself, from its own token and status
    assert cameras["living/cam2"]["health"] == "offline" and cameras["living/cam2"]["reason"] == "no frames for 6 s"
    assert cameras["living/cam1"]["health"] == "unknown"
    token.undeclare()
    wait_until(lambda: health()[0]["notify/main"]["health"] == "down")
    with EventStream(server.url + "/events") as es:
        wait_until(lambda: es.of("health"))
        [(_, h)] = es.of("health")[:1]
        assert {s["instance"]: s["health"] for s in h["services"] if s["service"] == "notify"} == {"main": "down"}


def test_garbage_on_the_dashboards_keys_is_counted_and_the_dashboard_goes_on(server, peer):
    for key in (keys.status(SITE, "tracker", "living"), keys.alarm(SITE, "living", "fall-x")):
        peer.publish(key, b"not a message at all")
    attic = CameraState(room="attic", camera="cam1", state="online", seq=1)
    peer.publish(keys.camera_state(SITE, "attic", "cam1"), attic)  # a camera the site lacks: no user may put it, the router drops it
    subs = lambda: server.get("/status").json()["bus"]["subscriptions"]  # noqa: E731
    skipped = lambda: server.get("/status").json()["dashboard"]["skipped"]  # noqa: E731
    wait_until(lambda: sum(subs()[keys.all_status(SITE)]["rejected"].values()) == 1
               and sum(subs()[keys.all_alarms(SITE)]["rejected"].values()) == 1)
    assert "camera-state: unknown camera" not in skipped()
    server.service.dashboard.on_camera_state(keys.camera_state(SITE, "attic", "cam1"), attic)  # what an open bus would deliver
    assert skipped()["camera-state: unknown camera"] == 1
    feeder = Feeder(peer, [walker(8)], until=1.5)
    try:
        wait_until(lambda: [p["id"] for p in server.get("/dashboard/state").json()["rooms"]["living"]["people"]] == [8])
    finally:
        feeder.close()
    assert all(s["handler_errors"] == 0 for s in subs().values())


def test_an_open_event_stream_does_not_hold_up_the_servers_shutdown(site):
    srv = ServerThread(AlarmService(site)).__enter__()
    es = EventStream(srv.url + "/events").__enter__()
    try:
        wait_until(lambda: es.of("health"))
        done = threading.Event()
        closer = threading.Thread(target=lambda: (srv.__exit__(None, None, None), done.set()), daemon=True)
        closer.start()
        assert done.wait(8), "the server waited for the event stream to end"
        assert es.ended.wait(5)
        assert not srv.thread.is_alive()
    finally:
        es.__exit__(None, None, None)


def test_the_page_is_served_without_secrets_and_with_a_policy_that_allows_no_image(server):
    for path in ("/", "/dashboard"):
        page = server.get(path)
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        assert 'id="alarms"' in page.text and 'id="rooms"' in page.text
        assert TOKEN not in page.text
        csp = page.headers["content-security-policy"]
        assert "img-src 'none'" in csp and "connect-src 'self'" in csp and "default-src 'none'" in csp
        assert "<img" not in page.text and "http://" not in page.text.replace("http://www.w3.org", "")
    js = server.get("/dashboard/static/app.js")
    assert js.status_code == 200 and js.headers["content-type"].startswith("text/javascript")
    assert "innerHTML" not in js.text  # text from the bus goes in as text
    assert server.get("/dashboard/static/app.css").headers["content-type"].startswith("text/css")
    missing = server.get("/dashboard/static/secrets.txt")
    assert missing.status_code == 404 and "no dashboard file" in missing.json()["detail"]


def test_the_state_snapshot_holds_positions_and_heights_only(server, peer):
    feeder = Feeder(peer, [walker(5)], until=1.5)
    try:
        state = wait_until(lambda: (s := server.get("/dashboard/state").json())["rooms"]["living"]["people"] and s)
    finally:
        feeder.close()
    [person] = state["rooms"]["living"]["people"]
    assert set(person) == {"id", "colour", "live", "cameras", "points"}
    assert all(len(p) == 4 and all(isinstance(v, (int, float)) for v in p) for p in person["points"])
    assert httpx.get(server.url + "/openapi.json").json()["paths"]["/events"]["get"]["summary"].startswith("Live updates")


def test_eldercare_alarm_as_a_process_serves_the_dashboard_and_stops_on_sigterm_with_a_stream_open(site, tmp_path):
    proc = eldercare("alarm", "--site", str(tmp_path / "site.yaml"))
    url = f"http://127.0.0.1:{site.services.alarm.port}"
    try:
        wait_port(site.services.alarm.port, 20)
        assert "eldercare" in httpx.get(url + "/", timeout=5).text
        assert httpx.get(url + "/dashboard/static/app.js", timeout=5).status_code == 200
        with EventStream(url + "/events") as es:
            wait_until(lambda: es.of("health") and es.of("room", "bedroom"))
            assert es.names()[0] == "layout"
            proc.send_signal(signal.SIGTERM)
            proc.wait(8)  # uvicorn would wait for the stream forever; the stream ends instead
            assert es.ended.wait(5)
    finally:
        stop(proc)
    assert proc.returncode == -signal.SIGTERM  # ended by its own signal handling, not killed


def test_a_lost_router_shows_in_the_health_within_seconds_and_clears_when_it_is_back(server, router):
    bus = lambda: server.get("/dashboard/state").json()["health"]["bus"]  # noqa: E731
    assert bus() is None
    router.stop()
    try:
        assert "router" in wait_until(bus, timeout=10)
    finally:
        router.start()
    wait_until(lambda: bus() is None, timeout=15)
