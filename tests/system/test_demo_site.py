"""The demo's run directory and its errors (fast: no processes but one CLI call)."""
import socket

import numpy as np
import pytest
import yaml

from helpers.procs import eldercare
from services.common.config import load_site
from services.demo.procs import child_env
from services.demo.site import DemoError, choose_ports, prepare, set_camera_start
from services.sim.scenario import ScenarioError
from services.sim.world import Simulation


def test_demo_site_plays_every_camera_of_the_scenario_with_its_saved_calibration(tmp_path):
    ds = prepare(tmp_path / "run", "fall-forward", dwell_s=12.0, port_base=0)
    site = load_site(ds.site_path)
    room = site.rooms[0]
    assert [c.id for c in room.cameras] == ["cam1", "cam2", "cam3", "cam4"]
    sim = Simulation(ds.scenario_path)
    for cam in room.cameras:
        assert cam.source == f"sim://{ds.scenario_path}?realtime=1#{cam.id}" and cam.realtime
        mine, truth = site.camera_model(room.id, cam.id), sim.camera(cam.id)
        np.testing.assert_allclose(mine.K, truth.K, atol=1e-6)
        pts = np.array([[3.0, 2.0, 0.8], [1.0, 3.5, 0.0], [5.0, 0.5, 1.7]])
        np.testing.assert_allclose(mine.project(pts).uv, truth.project(pts).uv, atol=1e-3)
    assert site.rules.fall.dwell_s == 12.0
    assert site.bus.mode == "client" and site.bus.connect == [ds.ports.router_endpoint]
    assert [(c.id, c.channels) for c in site.contacts] == [("family", ["console"])]
    assert site.storage.data_dir == str(ds.run_dir / "data")
    assert ds.reached_floor() == pytest.approx([6.9], abs=0.1)
    assert (ds.run_dir / "secrets" / "api_token").stat().st_mode & 0o077 == 0
    images = [p for p in ds.run_dir.rglob("*") if p.suffix.lower() in (".avi", ".mp4", ".png", ".jpg", ".jpeg")]
    assert images == [], "the demo writes no image or video: the cameras render inside the capture processes"


def test_a_subset_of_cameras_and_another_frame_rate_are_what_the_cameras_play(tmp_path):
    ds = prepare(tmp_path / "run", "walk", port_base=0, cameras=["cam1", "cam3"], fps=10.0)
    played = yaml.safe_load(ds.scenario_path.read_text())
    assert [c["id"] for c in played["cameras"]] == ["cam1", "cam3"] and played["fps"] == 10.0
    assert [c.id for c in ds.site.rooms[0].cameras] == ["cam1", "cam3"]
    assert all(c.fps == 10.0 for c in ds.site.rooms[0].cameras)
    assert ds.reached_floor() == []


@pytest.mark.parametrize("kwargs, words", [
    ({"cameras": ["cam1", "cam9"]}, ["cam9", "cam1, cam2, cam3, cam4"]),
    ({"dwell_s": 0.0}, ["--dwell", "positive"]),
    ({"port_base": 80}, ["--port-base 80", "0 (any free ports)"]),
])
def test_bad_demo_options_are_named(tmp_path, kwargs, words):
    with pytest.raises(DemoError) as exc:
        prepare(tmp_path / "run", "fall-forward", **{"port_base": 0, **kwargs})
    for w in words:
        assert w in str(exc.value)


def test_an_unknown_scenario_lists_the_library(tmp_path):
    with pytest.raises(ScenarioError) as exc:
        prepare(tmp_path / "run", "no-such-scenario", port_base=0)
    assert "fall-forward" in str(exc.value)


def test_fixed_ports_follow_the_base_and_a_busy_one_is_named():
    base = 20000 + (hash("eldercare-demo-test") % 20000)
    with socket.socket() as s:
        s.bind(("127.0.0.1", base + 1))
        s.listen()
        with pytest.raises(DemoError) as exc:
            choose_ports(base, ["cam1", "cam2"])
    assert f"alarm {base + 1}" in str(exc.value) and "--port-base" in str(exc.value)
    free = next(b for b in range(base + 20, base + 2000, 20) if _all_free(b, 12))
    ports = choose_ports(free, ["cam1", "cam2"])
    assert (ports.router, ports.alarm, ports.notify, ports.tracker, ports.capture) == (free, free + 1, free + 2, free + 3, {"cam1": free + 10, "cam2": free + 11})


def _all_free(base: int, n: int) -> bool:
    for p in range(base, base + n):
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", p))
            except OSError:
                return False
    return True


def test_a_restarted_camera_resumes_the_scenario_where_it_is(tmp_path):
    ds = prepare(tmp_path / "run", "fall-forward", port_base=0)
    set_camera_start(ds, "cam2", 12.5)
    site = load_site(ds.site_path)
    sources = {c.id: c.source for c in site.rooms[0].cameras}
    assert sources["cam2"] == f"sim://{ds.scenario_path}?realtime=1&start=12.500#cam2"
    assert sources["cam1"] == f"sim://{ds.scenario_path}?realtime=1#cam1"


def test_the_demo_never_hands_the_shell_s_twilio_credentials_to_its_services(tmp_path):
    env = child_env(tmp_path, {"PATH": "/bin", "TWILIO_AUTH_TOKEN": "x", "ELDERCARE_TWILIO_ACCOUNT_SID": "y", "ELDERCARE_API_TOKEN": "z"})
    assert env["PATH"] == "/bin" and env["ELDERCARE_SECRETS_DIR"] == str(tmp_path)
    assert not {"TWILIO_AUTH_TOKEN", "ELDERCARE_TWILIO_ACCOUNT_SID", "ELDERCARE_API_TOKEN"} & set(env)


def test_eldercare_demo_with_an_unknown_scenario_says_so_and_exits_2(tmp_path):
    proc = eldercare("demo", "--scenario", "no-such-scenario", "--no-browser", "--port-base", "0", "--run-dir", str(tmp_path / "run"))
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2, out
    assert "scenario file not found" in out and "fall-forward" in out and "Traceback" not in out
