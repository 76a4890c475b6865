"""The dashboard in a real headless Chromium (Debian's, driven by Playwright): a person walks, falls,
the alarm appears, a click acknowledges it. The screenshot lands in test-artifacts/dashboard.png."""
import os
import shutil
from pathlib import Path

import httpx
import pytest

from alarm.conftest import Feeder
from alarm.streams import LYING, STANDING, Person
from helpers.inproc import ServerThread, wait_until
from helpers.procs import ROOT
from services.alarm.service import AlarmService

from .conftest import TOKEN

sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is a test extra: pip install -e '.[test]'")
CHROMIUM = os.environ.get("ELDERCARE_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]
ARTIFACTS = ROOT / "test-artifacts"
pytestmark = pytest.mark.skipif(not Path(CHROMIUM).exists(), reason=f"no Chromium at {CHROMIUM} (apt-get install chromium)")


@pytest.fixture
def browser_page(tmp_path):
    """A fresh headless Chromium (its own profile in tmp_path) and a page in it; browser errors fail the test."""
    with sync_api.sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(str(tmp_path / "profile"), executable_path=CHROMIUM, headless=True,
                                                    args=FLAGS, viewport={"width": 1400, "height": 1300})
        page = ctx.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        try:
            yield page
        finally:
            ctx.close()
        assert not [e for e in errors if "401" not in e], errors  # the refused token is expected in the console


def test_a_person_walks_falls_and_the_alarm_is_acknowledged_with_a_click(site, peer, browser_page):
    page = browser_page
    expect = sync_api.expect
    ARTIFACTS.mkdir(exist_ok=True)
    with ServerThread(AlarmService(site)) as srv:
        wait_until(lambda: srv.get("/readyz").status_code == 200)
        page.goto(srv.url + "/")
        expect(page.locator("#conn")).to_have_attribute("data-state", "open", timeout=10_000)
        expect(page.locator("#bus-problem")).to_be_hidden()
        living = page.locator('svg.map[data-room="living"]')
        expect(living.locator('rect.furniture[data-furniture-id="sofa"]')).to_have_count(1)
        expect(living.locator('rect.zone[data-zone-id="front-door"]')).to_have_count(1)
        expect(living.locator("g.camera")).to_have_count(4)
        expect(page.locator('#services tr[data-service="alarm/main"]')).to_have_attribute("data-health", "ok", timeout=10_000)

        # walks from (1, 1) to (3.5, 2.5) in 4 s, falls at 5 s, lies there
        person = Person(7, (1.0, 1.0), [(0.0, STANDING), (5.0, STANDING), (5.8, LYING)],
                        moves=[(0.0, 1.0, 1.0), (4.0, 3.5, 2.5)])
        feeder = Feeder(peer, [person], until=20.0)
        try:
            dot = living.locator('g.person[data-track-id="7"]')
            expect(dot).to_have_count(1, timeout=10_000)
            x0 = float(dot.get_attribute("data-x"))
            wait_until(lambda: float(dot.get_attribute("data-x")) > x0 + 1.0, timeout=10)  # it moves on the map
            assert int(dot.get_attribute("data-trail")) > 3
            chart = page.locator('figure.chart[data-track-id="7"] canvas')
            wait_until(lambda: int(chart.get_attribute("data-samples") or 0) > 10, timeout=10)

            row = page.locator('#alarms tr[data-kind="fall"]')
            expect(row).to_have_attribute("data-state", "confirmed", timeout=20_000)
            expect(dot).to_have_attribute("data-low", "true")
            assert float(chart.get_attribute("data-last-z")) < site.floor_height("living")
            expect(living.locator("g.alarm-marker")).to_have_count(1)
            alarm_id = row.get_attribute("data-alarm-id")

            page.screenshot(path=str(ARTIFACTS / "dashboard-confirmed.png"), full_page=True)
            # acknowledge: the page asks for the token; a wrong one is refused and asked again
            row.locator("button.ack").click()
            expect(page.locator("#token-dialog")).to_be_visible()
            page.fill("#token-input", "not-the-token")
            page.fill("#by-input", "ana")
            page.click("#token-ok")
            expect(page.locator("#token-error")).to_contain_text("refused")
            page.fill("#token-input", TOKEN)
            page.click("#token-ok")
            expect(row).to_have_attribute("data-state", "acknowledged", timeout=10_000)
            expect(row.locator("button.ack")).to_have_count(0)
            expect(row).to_contain_text("ana")
        finally:
            feeder.close()

        detail = httpx.get(f"{srv.url}/alarms/{alarm_id}", timeout=5).json()
        assert detail["state"] == "acknowledged"
        assert detail["history"][-1]["by"] == "ana"
        assert TOKEN not in page.content()  # kept in the tab's sessionStorage, never written into the page
        assert page.locator("img").count() == 0
        page.screenshot(path=str(ARTIFACTS / "dashboard.png"), full_page=True)
        assert (ARTIFACTS / "dashboard.png").stat().st_size > 10_000
