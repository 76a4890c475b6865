"""A session the router refuses (wrong password, unknown user, no user) is told apart in /readyz
from a router that is down: Zenoh itself says nothing to a refused client, it only retries."""
from __future__ import annotations

import pytest

from services.common.bus import Bus

from .secured import Secured, wait_for


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    s = Secured(tmp_path_factory.mktemp("refused"))
    yield s
    s.stop()


def _bus(box: Secured, user: str | None, password_file) -> Bus:
    cfg = box.bus_config(user, password_file).model_copy(update={"refused_after_s": 1.0})
    bus = Bus(cfg, "test/refused")
    bus.open_in_background()
    return bus


@pytest.mark.parametrize("user", ["alarm", "nobody", None], ids=["wrong-password", "unknown-user", "no-user"])
def test_a_refused_session_says_so_and_names_the_user_but_not_the_password(box, tmp_path, user):
    wrong = tmp_path / "wrong"
    wrong.write_text("not-the-password-of-anyone-0123456789abcdef\n")
    bus = _bus(box, user, wrong if user else None)
    try:
        assert wait_for(lambda: "refused?" in (bus.readiness() or ""), 10.0), bus.readiness()
        why = bus.readiness()
        assert f"tcp/127.0.0.1:{box.port}" in why
        assert (f"bus user {user}, password from file {wrong}" in why) if user else ("no bus user set" in why)
        assert "not-the-password" not in why
    finally:
        bus.close()


def test_a_router_that_is_down_is_not_called_a_refusal(tmp_path):
    down = Secured(tmp_path)
    bus = _bus(down, "alarm", None)
    try:
        assert wait_for(lambda: bus.readiness() is None, 15.0), bus.readiness()
        bus.close()
        down.stop()
        bus = _bus(down, "alarm", None)  # a service started while its router is down
        assert wait_for(lambda: "no router answers there" in (bus.readiness() or ""), 10.0), bus.readiness()
        assert "refused" not in bus.readiness()
    finally:
        bus.close()
        down.stop()


def test_the_right_password_opens_and_is_ready(box):
    bus = _bus(box, "alarm", None)
    try:
        assert wait_for(lambda: bus.readiness() is None, 15.0), bus.readiness()
    finally:
        bus.close()
