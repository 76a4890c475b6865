import signal
from pathlib import Path

from helpers.inproc import ServerThread, wait_until
from helpers.procs import free_port
from services.common.config import load_site
from services.common.config.site import BusConfig
from services.common.service import Service

EXAMPLE = Path(__file__).resolve().parents[2] / "deploy" / "examples" / "site.yaml"


class Probe(Service):
    name = "probe"
    status_period_s = 0.2

    def details(self):
        return {"probe": {"answer": 42}}


def test_four_endpoints_and_readyz_follows_the_bus(router):
    site = load_site(EXAMPLE)
    svc = Probe(site, "one", "127.0.0.1", free_port(), router.bus_config("operator"))  # a tool's user: readiness follows its session
    with ServerThread(svc) as srv:
        assert srv.get("/livez").json() == {"alive": True}
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        status = srv.get("/status").json()
        assert status["service"] == "probe" and status["instance"] == "one" and status["ready"] is True
        assert status["probe"] == {"answer": 42}
        metrics = srv.get("/metrics").text
        assert 'eldercare_ready{instance="one",service="probe"} 1.0' in metrics
        assert 'eldercare_bus_connected{instance="one",service="probe"} 1.0' in metrics

        router.stop(signal.SIGKILL)
        r = wait_until(lambda: (lambda r: r if r.status_code == 503 else None)(srv.get("/readyz")))
        assert any("no Zenoh router reachable" in reason for reason in r.json()["reasons"])
        assert srv.get("/livez").status_code == 200  # alive, just not ready
        assert 'eldercare_bus_connected{instance="one",service="probe"} 0.0' in srv.get("/metrics").text

        router.start()
        wait_until(lambda: srv.get("/readyz").status_code == 200, timeout=20)


def test_readyz_is_503_while_the_router_is_not_there_yet():
    site = load_site(EXAMPLE)
    svc = Probe(site, "two", "127.0.0.1", free_port(), BusConfig(mode="client", connect=[f"tcp/127.0.0.1:{free_port()}"]))
    with ServerThread(svc) as srv:
        r = srv.get("/readyz")
        assert r.status_code == 503
        assert r.json()["reasons"][0].startswith("bus: connecting to tcp/127.0.0.1:")
