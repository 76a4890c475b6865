"""``bus.passwords_dir``: every service of a box on one host from one site file, each as its own bus user."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers.inproc import ServerThread, wait_until
from helpers.procs import free_port
from services.common import buspolicy
from services.common.config.site import BusConfig
from services.common.service import Service
from services.common.config import load_site

from .secured import Secured, wait_for


class Probe(Service):
    name = "tracker"  # a service of the site: the tracker of the living room


def test_a_service_without_a_user_takes_its_own_instance_s_user_from_the_directory(monkeypatch):
    monkeypatch.delenv("ELDERCARE_BUS_USER", raising=False)
    cfg = BusConfig(connect=["tcp/127.0.0.1:7447"], passwords_dir="bus/main/passwords")
    own = buspolicy.own_session(cfg, "capture", "living.cam2", Path("/etc/eldercare"))
    assert own.user == "capture.living.cam2" and own.password_file == "/etc/eldercare/bus/main/passwords/capture.living.cam2"
    assert buspolicy.own_session(cfg.model_copy(update={"passwords_dir": "/abs"}), "alarm", "main", Path("/x")).password_file == "/abs/alarm"
    assert buspolicy.own_session(cfg.model_copy(update={"user": "operator"}), "alarm", "main", Path("/x")).user == "operator"
    assert buspolicy.own_session(BusConfig(), "alarm", "main", Path("/x")).user is None  # no directory: no user (open router)
    monkeypatch.setenv("ELDERCARE_BUS_USER", "notify")  # a container's own identity wins over the directory
    assert buspolicy.own_session(cfg, "alarm", "main", Path("/x")) is cfg


@pytest.mark.parametrize("passwords", ["the box's", "none"])
def test_a_service_on_the_generated_router_is_let_in_with_the_directory_and_refused_without(tmp_path, monkeypatch, passwords):
    monkeypatch.delenv("ELDERCARE_BUS_USER", raising=False)
    box = Secured(tmp_path)
    try:
        site = load_site(box.site)
        bus = BusConfig(connect=[f"tcp/127.0.0.1:{box.port}"], refused_after_s=1.0,
                        passwords_dir=str(box.out / "main" / "passwords") if passwords == "the box's" else None)
        svc = Probe(site.model_copy(update={"bus": bus}), "living", "127.0.0.1", free_port())
        with ServerThread(svc) as srv:
            if passwords == "none":
                assert wait_for(lambda: "no bus user set" in str(srv.get("/readyz").json()["reasons"]), 15.0)
            else:
                wait_until(lambda: srv.get("/readyz").status_code == 200, timeout=15)
                assert svc.bus.cfg.user == "tracker.living"
    finally:
        box.stop()
