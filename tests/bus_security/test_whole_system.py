"""The whole system on the secured bus: a fall is still confirmed and notified.

If the generated access control missed one key a service needs, the system would go quiet
without an error (Zenoh drops what a rule does not allow); so this runs the real services, each
with only its own generated credentials (``ELDERCARE_BUS_USER`` and its password file, as a
container gets them), through ``eldercare router --config`` with the generated configuration, on
the demo's site (services/demo/site.py: fall-forward, simulated cameras cam1 and cam2, console
notifications, no traffic beyond 127.0.0.1).
"""
from __future__ import annotations

import threading
import time

import httpx

from helpers.procs import eldercare, stop
from services.common.config.site import BusConfig
from services.common.messages import decode
from services.common.schema import AlarmEvent
from services.demo.site import ROOM_ID, prepare

from .secured import RouterProc, cli, open_session

DWELL_S = 3.0


class Service:
    """An eldercare service process with its own bus credentials; output drained (a full pipe would block it)."""

    def __init__(self, user: str, passwords, secrets_dir, *args: str):
        env = {"ELDERCARE_BUS_USER": user, "ELDERCARE_BUS_PASSWORD_FILE": str(passwords / user),
               "ELDERCARE_SECRETS_DIR": str(secrets_dir), "OMP_NUM_THREADS": "1"}
        self.proc = eldercare(*args, env=env)
        self.lines: list[str] = []
        threading.Thread(target=lambda: self.lines.extend(self.proc.stdout), daemon=True).start()


def test_a_fall_is_confirmed_and_notified_with_every_service_on_its_own_credentials(tmp_path):
    ds = prepare(tmp_path / "run", "fall-forward", dwell_s=DWELL_S, port_base=0, cameras=["cam1", "cam2"])
    out = tmp_path / "bus"
    r = cli("deploy", "bus-secrets", str(ds.site_path), "--out", str(out), "--router-dir", str(out / "main" / "router"),
            "--listen", ds.ports.router_endpoint)
    assert r.returncode == 0, r.stderr
    passwords, secrets_dir, site = out / "main" / "passwords", ds.run_dir / "secrets", str(ds.site_path)
    router = RouterProc(out / "main" / "router" / "router.json5", int(ds.ports.router_endpoint.rsplit(":", 1)[1]))
    services: list[Service] = []
    events: list = []
    operator = open_session(BusConfig(mode="client", connect=[ds.ports.router_endpoint], user="operator",
                                      password_file=str(passwords / "operator")))
    try:
        operator.declare_subscriber(f"eldercare/{ds.site.site}/*/alarms/*", lambda s: events.append(s.payload.to_bytes()))
        p = ds.ports
        services += [Service("alarm", passwords, secrets_dir, "alarm", "--site", site, "--port", str(p.alarm)),
                     Service("notify", passwords, secrets_dir, "notify", "--site", site, "--port", str(p.notify)),
                     Service(f"tracker.{ROOM_ID}", passwords, secrets_dir, "tracker", "--site", site, "--room", ROOM_ID, "--port", str(p.tracker))]
        services += [Service(f"capture.{ROOM_ID}.{c}", passwords, secrets_dir, "capture", "--site", site, "--room", ROOM_ID,
                             "--camera", c, "--port", str(p.capture[c])) for c in ds.cameras]
        deadline = time.monotonic() + ds.reached_floor()[0] + DWELL_S + 90
        confirmed = None
        while confirmed is None and time.monotonic() < deadline:
            time.sleep(0.5)
            confirmed = next((e for e in (decode(b, AlarmEvent) for b in list(events)) if e.kind == "fall" and e.state == "confirmed"), None)
            for s in services:
                assert s.proc.poll() is None, f"{s.proc.args} exited:\n{''.join(s.lines)}"
        assert confirmed, "no fall alarm confirmed on the secured bus:\n" + "\n".join(
            f"--- {s.proc.args[3:6]}\n{''.join(s.lines[-20:])}" for s in services)
        headers = {"Authorization": f"Bearer {ds.api_token}"}
        url = f"http://127.0.0.1:{p.notify}/notifications?alarm={confirmed.alarm_id}"
        rows: list = []
        end = time.monotonic() + 20
        while not rows and time.monotonic() < end:
            time.sleep(0.5)
            resp = httpx.get(url, headers=headers, timeout=3)
            rows = resp.json().get("notifications", []) if resp.status_code == 200 else []
        assert rows and rows[0]["channel"] == "console", f"notify did not notify the confirmed alarm: {resp.status_code} {resp.text}"
    finally:
        operator.close()
        for s in services:
            stop(s.proc)
        router.stop()
