"""Two rooms on two edge boxes: two compose projects on two Docker networks, routers linked over mutual TLS.

Box "main" runs the living room (empty), alarm and notify, and accepts the other box's router on
7448 (``--publish-router 7448``); box "bedroom" runs only the bedroom's captures and tracker
(``--rooms bedroom --no-site-services --box bedroom``) and its router dials main's. The bus
secrets of both boxes are made at once on "the installer's machine" as docs/DEPLOY.md says
(``eldercare deploy bus-secrets --box main=living,site --box bedroom=bedroom`` and ``eldercare
deploy ca``) and each box gets its own ``deploy/bus/<box>/``: every service has its own user and
password, each router its generated access control, and the routers link over mutual TLS with
certificates of the site's CA. The boxes are separate bridge
networks; the link goes through the host, as between two machines of a home network: main
publishes 7448 on the bedroom network's gateway address, which the bedroom's router dials (and
which main's certificate names). A fall in the bedroom is confirmed by main's alarm and notified
by main's notify (console); main's dashboard, opened in headless Chromium from the host, shows
both rooms and the alarm; a tracker an operator stops leaves its room reported not watched.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from contextlib import ExitStack

import pytest

from services.deploy.simsite import SimRoom, empty_room, fall_cycle

from .engine import ROOT, compose_words
from .stack import Stack, eventually, project_dir, project_name, remove_project

DWELL_S = 20.0
EMPTY_S = 75.0  # the stacks are healthy (about 60 s after `up` here) before she comes in
LIE_S = 70.0  # on the floor long enough for the dashboard to be looked at while the alarm is confirmed
SILENT_S = 10.0  # reliability.watching.tracker_silent_s: short for the drill
CHROMIUM = os.environ.get("ELDERCARE_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
FACTS: dict = {}
ARTIFACTS = ROOT / "test-artifacts" / "docker"

pytestmark = pytest.mark.timeout(900)


BOXES = ("--box", "main=living,site", "--box", "bedroom=bedroom")


def bus_secrets(site: Path, out: Path, link: str | None) -> None:
    """docs/DEPLOY.md's commands on the installer's machine: both boxes' users, passwords and routers
    (the bedroom's router dials the hub at ``link``:7448) and the site's CA with a certificate per box."""
    hub = ("--hub-endpoint", f"tls/{link}:7448") if link else ()
    for args in (("bus-secrets", str(site), "--out", str(out), *BOXES, *hub),
                 ("ca", str(site), "--out", str(out), *BOXES, *(("--san", f"IP:{link}") if link else ()))):
        proc = subprocess.run([sys.executable, "-m", "services.cli", "deploy", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr


def install_bus(stack: Stack, out: Path, box: str) -> None:
    """Copy the box's own deploy/bus/<box>/ to it (nothing of the other box, nor the CA's key)."""
    dst = stack.dir / "deploy" / "bus" / box
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(out / box, dst)


def write_artifacts(main: Stack, bedroom: Stack) -> None:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / "two-boxes.json").write_text(json.dumps(FACTS, indent=2) + "\n")
    (ARTIFACTS / "two-boxes.log").write_text(main.logs(tail=300) + "\n" + bedroom.logs(tail=300))


@pytest.fixture(scope="module")
def boxes(image, versions, tmp_path_factory):
    rooms = [SimRoom("living", empty_room(), ["cam1", "cam3"]), SimRoom("bedroom", fall_cycle(LIE_S, EMPTY_S), ["cam1", "cam2", "cam3"])]
    compose = compose_words(versions)
    extra = {"reliability": {"watching": {"tracker_silent_s": SILENT_S}}}
    bedroom = Stack(project_name("ecbed"), project_dir("box-bedroom"), compose, image.ref, rooms, dwell_s=DWELL_S, sms=False,
                    offline_s=30.0, site_extra=extra)
    main = Stack(project_name("ecmain"), project_dir("box-main"), compose, image.ref, rooms, dwell_s=DWELL_S, sms=False,
                 offline_s=30.0, site_extra=extra, token=bedroom.token, alarm_port=bedroom.alarm_port, notify_port=bedroom.notify_port)
    bus = tmp_path_factory.mktemp("installer") / "bus"
    bedroom_args = ("--rooms", "bedroom", "--no-site-services", "--box", "bedroom")
    with ExitStack() as cleanup:
        for stack in (bedroom, main):
            cleanup.callback(lambda s=stack: remove_project(s.name, s.dir, s.compose))
        cleanup.callback(write_artifacts, main, bedroom)
        bedroom.write()
        bus_secrets(bedroom.dir / "site" / "site.yaml", bus, None)  # its network (and so the link address) comes with its project
        install_bus(bedroom, bus, "bedroom")
        bedroom.generate(*bedroom_args)
        bedroom.c("up", "--no-start", "--no-build")
        link = bedroom.network_gateway()  # the bedroom box reaches "the main box" here
        bus_secrets(bedroom.dir / "site" / "site.yaml", bus, link)  # again with the hub's address: the passwords are kept
        main.publish_address = link
        main.write()
        install_bus(main, bus, "main")
        install_bus(bedroom, bus, "bedroom")
        main.generate("--rooms", "living", "--publish-router", "7448")
        bedroom.generate(*bedroom_args)
        FACTS["bus_users"] = {"main": sorted(p.name for p in (main.dir / "deploy" / "bus" / "main" / "passwords").iterdir()),
                              "bedroom": sorted(p.name for p in (bedroom.dir / "deploy" / "bus" / "bedroom" / "passwords").iterdir())}
        main.c("up", "--no-start", "--no-build")
        main.epoch = bedroom.epoch = time.time()
        main.write()
        bedroom.write()
        main.up_at = time.monotonic()
        main.c("up", "-d", "--no-build", timeout=300)
        bedroom.c("up", "-d", "--no-build", timeout=300)
        yield main, bedroom


def test_each_box_runs_only_its_rooms_and_both_become_healthy(boxes):
    main, bedroom = boxes
    assert set(main.services()) == {"zenoh", "alarm", "notify", "tracker-living", "capture-living-cam1", "capture-living-cam3"}
    assert set(bedroom.services()) == {"zenoh", "tracker-bedroom", "capture-bedroom-cam1", "capture-bedroom-cam2", "capture-bedroom-cam3"}
    main.wait_healthy(timeout=180)
    bedroom.wait_healthy(timeout=120)
    FACTS["two_boxes_healthy_s"] = round(time.monotonic() - main.up_at, 1)
    # the bedroom's tracks reach main's alarm over the link: both rooms are watched there
    watched = eventually(lambda: all(w["watched"] for w in main.api("/status").json()["watching"].values()), 60, 1.0)
    assert watched, main.api("/status").json()["watching"]


def test_a_fall_on_the_bedroom_box_is_confirmed_and_notified_by_the_main_box(boxes):
    main, bedroom = boxes
    room = bedroom.rooms[1]
    floor_at = bedroom.next_floor_time(room)
    alarm = eventually(lambda: (a := main.fall_alarm_near(floor_at)) and a["state"] == "confirmed" and a,
                       floor_at + DWELL_S + 25 - time.time(), 0.5)
    assert alarm and alarm["room"] == "bedroom", f"{main.alarms()}\n{bedroom.logs('zenoh', 20)}\n{main.logs('zenoh', 20)}"
    detail = main.api(f"/alarms/{alarm['alarm_id']}").json()
    t_confirmed = next(c["t"] for c in detail["history"] if c["state"] == "confirmed")
    FACTS["two_boxes_confirmed_after_floor_s"] = round(t_confirmed - floor_at, 1)
    assert t_confirmed - floor_at <= DWELL_S + 10
    notified = eventually(lambda: console_lines(main, alarm["alarm_id"]), 30, 1.0)
    assert notified and len([ln for ln in notified if f"[alarm {alarm['alarm_id']}/0" in ln]) == 1, notified
    main.note(f"two boxes (TLS link): the bedroom box's fall confirmed by main {t_confirmed - floor_at:.1f} s after the floor, notified once")
    main.fall_alarm = alarm["alarm_id"]


def console_lines(box: Stack, alarm_id: str) -> list[str]:
    return [line for line in box.logs("notify", tail=2000).splitlines() if "NOTIFY" in line and alarm_id in line]


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"no Chromium at {CHROMIUM} (apt-get install chromium)")
def test_the_dashboard_of_the_main_box_shows_both_rooms_and_the_alarm_in_headless_chromium(boxes, tmp_path):
    box = boxes[0]
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is a test extra: pip install -e '.[test]'")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync"]
    expect = sync_api.expect
    with sync_api.sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(str(tmp_path / "profile"), executable_path=CHROMIUM, headless=True,
                                                    args=flags, viewport={"width": 1400, "height": 1300})
        try:
            page = ctx.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(f"http://{box.publish_address}:{box.alarm_port}/")
            expect(page.locator("#conn")).to_have_attribute("data-state", "open", timeout=15_000)
            for room, cams in (("living", 2), ("bedroom", 3)):
                svg = page.locator(f'svg.map[data-room="{room}"]')
                expect(svg.locator("g.camera")).to_have_count(cams, timeout=10_000)
                expect(svg.locator('rect.furniture[data-furniture-id="sofa"]')).to_have_count(1)
            row = page.locator(f'#alarms tr[data-alarm-id="{box.fall_alarm}"]')
            expect(row).to_have_attribute("data-state", "confirmed", timeout=10_000)
            expect(page.locator('svg.map[data-room="bedroom"] g.alarm-marker')).to_have_count(1)
            expect(page.locator('svg.map[data-room="living"] g.alarm-marker')).to_have_count(0)
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(ARTIFACTS / "dashboard-two-boxes.png"), full_page=True)
            assert not errors, errors
        finally:
            ctx.close()
    FACTS["dashboard"] = "both rooms' maps (cameras, furniture), the confirmed bedroom alarm and its marker, from the host in headless Chromium"


def test_a_tracker_an_operator_stops_leaves_its_room_reported_not_watched_and_notified(boxes):
    """`docker stop` (or `docker kill`) is an operator's stop: Docker does not restart the container.
    The room is then not watched, and somebody is told."""
    box = boxes[0]
    box.c("stop", "-t", "5", "tracker-living")
    stopped = time.time()
    alarm = eventually(lambda: next((a for a in box.alarms("not_watching") if a["room"] == "living" and a["created"] > stopped - 1), None),
                       SILENT_S + 30, 0.5)
    assert alarm, box.api("/status").json()["watching"]
    FACTS["tracker_stopped_not_watching_s"] = round(alarm["created"] - stopped, 1)
    assert alarm["state"] == "confirmed" and "tracker" in alarm["reason"], alarm
    watching = box.api("/status").json()["watching"]
    assert watching["living"]["watched"] is False and watching["bedroom"]["watched"] is True, watching
    assert box.health("tracker-living") == "exited"
    assert eventually(lambda: console_lines(box, alarm["alarm_id"]), 30, 1.0), box.logs("notify", 30)
    box.c("start", "tracker-living")
    box.wait_healthy(["tracker-living"], timeout=90)
    resolved = eventually(lambda: box.api(f"/alarms/{alarm['alarm_id']}").json()["state"] == "resolved", 30, 0.5)
    assert resolved, box.api(f"/alarms/{alarm['alarm_id']}").json()
    box.note(f"tracker-living stopped: not_watching alarm after {FACTS['tracker_stopped_not_watching_s']} s "
             f"(tracker_silent_s {SILENT_S:g}), notified; resolved once it was started again")
