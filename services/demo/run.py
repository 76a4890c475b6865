"""The demo: the whole system as local processes on 127.0.0.1, simulated cameras playing a fall.

Order of start: the Zenoh router; alarm, notify and tracker (waited for until they answer
``/livez``, so nothing the cameras send is lost); one capture per camera.  The supervisor then
follows the alarm events on the bus and prints each change, shows the console notifications
from notify's output, restarts any process that dies (like ``restart: unless-stopped``), and on
Ctrl-C / SIGTERM / ``--duration`` stops the captures and the tracker first, then alarm and
notify, then the router: SIGTERM, a wait, SIGKILL for stragglers.

The scenario clock: each capture's ``/status`` says how many frames its simulated camera has
played; the first camera to come online fixes t = 0 (cameras start within a fraction of a
second of each other; the spread is printed).  A capture restarted mid-scenario resumes the
scenario where it is now, as a real camera keeps running while its capture process is down.
"""
from __future__ import annotations

import json
import os
import re
import socket
import sys
import threading
import time
import urllib.error
import urllib.request
import webbrowser
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from services.common import buspolicy
from services.sim.scenario import ScenarioError

from .follow import Follower
from .procs import ChildSpec, Supervisor, child_env
from .site import DEFAULT_PORT_BASE, ROOM_ID, DemoError, DemoSite, prepare, set_camera_start

NOTIFY_LINE = re.compile(r"(?:NOTIFY|DRY-RUN) .*")
NOTIFY_ALARM = re.compile(r"NOTIFY .*?\[(\w+) ([^/\]\s]+)/")
SHOWN = re.compile(r" (ERROR|CRITICAL) |^(ERROR|CRITICAL):|^Traceback|Error: ")


@dataclass
class DemoOptions:
    scenario: str = "fall-forward"
    dwell_s: float = 20.0
    duration_s: float | None = None  # None: until Ctrl-C
    exit_on_alarm: bool = False  # exit 0 once a fall alarm is confirmed and notified (1 if --duration ends first)
    port_base: int = DEFAULT_PORT_BASE  # 0: any free ports
    run_dir: Path | None = None  # default var/demo/<time>
    cameras: list[str] | None = None
    fps: float | None = None
    browser: bool = True
    restart_delay_s: float = 1.0
    camera_offline_s: float | None = None
    verbose: bool = False
    log_level: str = "INFO"
    startup_timeout_s: float = 90.0


def http_json(url: str, timeout: float = 1.0) -> dict | None:
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return json.loads(r.read())
    except (urllib.error.URLError, OSError, ValueError):
        return None


class Demo:
    def __init__(self, opts: DemoOptions, out: TextIO | None = None):
        self.opts = opts
        self.out = out or sys.stdout
        self._say_lock = threading.Lock()
        self.ds: DemoSite | None = None
        self.sup: Supervisor | None = None
        self.follower: Follower | None = None
        self.started = time.time()
        self.t0: float | None = None  # wall time of scenario t = 0
        self.cam_t0: dict[str, float] = {}  # camera -> wall time of its scenario t = 0
        self.cam_latency: dict[str, float] = {}  # camera -> seconds from launching its capture to its first frame
        self.launched: dict[str, float] = {}
        self.notified: dict[str, int] = {}  # alarm id -> console notifications seen
        self._next_probe = 0.0
        self._ended_said = False

    # ------------------------------------------------------------- console
    def say(self, line: str) -> None:
        with self._say_lock:
            print(line, file=self.out, flush=True)

    def _on_line(self, name: str, line: str) -> None:
        m = NOTIFY_LINE.search(line)
        if m and name == "notify":
            a = NOTIFY_ALARM.search(line)
            if a:
                self.notified[a.group(2)] = self.notified.get(a.group(2), 0) + 1
            self.say(f"   notification: {m.group(0)}")
        elif self.opts.verbose or SHOWN.search(line):
            self.say(f"   [{name}] {line}")

    def scenario_t(self) -> float | None:
        return None if self.t0 is None else time.time() - self.t0

    # ------------------------------------------------------------- state
    def write_state(self) -> None:
        ds, sup = self.ds, self.sup
        if ds is None or sup is None:
            return
        state = {
            "pid": os.getpid(), "run_dir": str(ds.run_dir), "site": str(ds.site_path), "site_id": ds.site.site, "room": ROOM_ID,
            "scenario": ds.scenario.name, "dwell_s": ds.dwell_s, "reached_floor": ds.reached_floor(), "cameras": ds.cameras,
            "started": self.started, "scenario_t0": self.t0, "camera_t0": self.cam_t0, "ports": ds.ports.named(),
            "router": ds.ports.router_endpoint, "dashboard": self.dashboard_url, "api_token_file": str(ds.run_dir / "secrets" / "api_token"),
            "processes": {name: c.info() for name, c in sup.children.items()},
        }
        write_json(ds.run_dir / "demo.json", state)

    @property
    def dashboard_url(self) -> str:
        return f"http://127.0.0.1:{self.ds.ports.alarm}/" if self.ds else ""

    # ------------------------------------------------------------- start
    def _specs(self) -> tuple[list[ChildSpec], list[ChildSpec]]:
        ds = self.ds
        assert ds is not None
        site, p = str(ds.site_path), ds.ports
        lvl = ["--log-level", self.opts.log_level]
        services = [ChildSpec("alarm", [*lvl, "alarm", "--site", site, "--port", str(p.alarm)], p.alarm, env=ds.bus_env("alarm")),
                    ChildSpec("notify", [*lvl, "notify", "--site", site, "--port", str(p.notify)], p.notify, env=ds.bus_env("notify")),
                    ChildSpec("tracker", [*lvl, "tracker", "--site", site, "--room", ROOM_ID, "--port", str(p.tracker)], p.tracker,
                              env=ds.bus_env("tracker", ROOM_ID))]
        captures = [ChildSpec(f"capture-{c}", [*lvl, "capture", "--site", site, "--room", ROOM_ID, "--camera", c, "--port", str(p.capture[c])],
                              p.capture[c], before_restart=self._resume_hook(c), env=ds.bus_env("capture", f"{ROOM_ID}.{c}"))
                    for c in ds.cameras]
        return services, captures

    def _resume_hook(self, camera: str):
        def hook() -> None:
            if self.t0 is not None and self.ds is not None:
                start = time.time() + self.cam_latency.get(camera, 2.0) - self.t0
                set_camera_start(self.ds, camera, max(0.0, start))
        return hook

    def _wait(self, what: str, ready, stop: threading.Event) -> bool:
        deadline = time.monotonic() + self.opts.startup_timeout_s
        while not stop.is_set():
            self.sup.check()  # type: ignore[union-attr]
            if ready():
                return True
            if time.monotonic() > deadline:
                raise DemoError(f"{what} did not come up within {self.opts.startup_timeout_s:g} s (see {self.ds.run_dir / 'logs'})")  # type: ignore[union-attr]
            stop.wait(0.1)
        return False

    def _start(self, stop: threading.Event) -> bool:
        o = self.opts
        run_dir = o.run_dir or Path("var") / "demo" / time.strftime("%Y%m%d-%H%M%S")
        self.ds = ds = prepare(run_dir, o.scenario, o.dwell_s, o.port_base, o.cameras, o.fps, o.camera_offline_s)
        sc = ds.scenario
        self.say(f"eldercare demo: scenario {sc.name} ({sc.duration_s:g} s), {len(ds.cameras)} simulated cameras "
                 f"({', '.join(ds.cameras)}) at {sc.fps:g} fps, fall dwell {ds.dwell_s:g} s")
        self.say(f"   {sc.description}")
        self.say(f"run directory {ds.run_dir} (site.yaml, scenario.yaml, logs/, data/)")
        self.sup = sup = Supervisor(ds.run_dir / "logs", child_env(ds.run_dir / "secrets"), self._on_line, self.write_state,
                                    o.restart_delay_s, self.say)
        # the router runs what `eldercare deploy bus-secrets` makes for a box: every session authenticated, default-deny access control
        sup.start(ChildSpec("router", ["--log-level", o.log_level, "router", "--config", str(ds.router_config)], ds.ports.router))
        if not self._wait("the Zenoh router", lambda: port_open(ds.ports.router), stop):
            return False
        self.follower = Follower(ds.site.site, ds.ports.router_endpoint, ds.run_dir / "alarms.jsonl", self.say, self.scenario_t,
                                 {r.id: r.name or r.id for r in ds.site.rooms}, ds.password_file(buspolicy.OPERATOR))
        self.follower.start()
        services, captures = self._specs()
        for spec in services:
            sup.start(spec)
        for spec in services:
            if not self._wait(spec.name, lambda s=spec: http_json(f"http://127.0.0.1:{s.port}/livez", 0.5) is not None, stop):
                return False
        for spec in captures:
            sup.start(spec)
            self.launched[spec.name.removeprefix("capture-")] = time.time()
        self._print_running()
        return True

    def _print_running(self) -> None:
        ds, sup = self.ds, self.sup
        assert ds is not None and sup is not None
        self.say("running (each an `eldercare` process on 127.0.0.1):")
        for name, c in sup.children.items():
            where = ds.ports.router_endpoint if name == "router" else f"http://127.0.0.1:{c.spec.port}/status"
            self.say(f"   {name:14s} pid {c.pid:<7d} {where}")
        falls = ds.reached_floor()
        if falls:
            self.say(f"the scenario: someone reaches the floor at t={falls[0]:.1f} s -> fall alarm expected at about "
                     f"t={falls[0] + ds.dwell_s:.1f} s (dwell {ds.dwell_s:g} s)")
        else:
            self.say("the scenario has no fall: no fall alarm is expected")
        self.say(f"Dashboard: {self.dashboard_url}   (alarms: {self.dashboard_url}alarms, notifications: "
                 f"http://127.0.0.1:{ds.ports.notify}/notifications; API token in {ds.run_dir / 'secrets' / 'api_token'})")
        self.say("Ctrl-C stops everything.")
        if self.opts.browser and (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or sys.platform == "darwin"):
            try:
                webbrowser.open(self.dashboard_url)
            except webbrowser.Error:
                pass

    # -------------------------------------------------------------- clock
    def _probe_clock(self) -> None:
        """Read the cameras' frame counts until every one has played its first frame."""
        ds = self.ds
        if ds is None or len(self.cam_t0) == len(ds.cameras) or time.monotonic() < self._next_probe:
            return
        self._next_probe = time.monotonic() + 0.2
        for cam in ds.cameras:
            if cam in self.cam_t0:
                continue
            st = http_json(f"http://127.0.0.1:{ds.ports.capture[cam]}/status", 0.5)
            c = (st or {}).get("camera") or {}
            if c.get("state") == "online" and c.get("frames", 0) > 0:
                now = time.time()
                self.cam_t0[cam] = now - c["frames"] / ds.scenario.fps
                self.cam_latency[cam] = self.cam_t0[cam] - self.launched.get(cam, now)
                if self.t0 is None:
                    self.t0 = self.cam_t0[cam]
                    self.say(f"   scenario clock started at {time.strftime('%H:%M:%S', time.localtime(self.t0))} "
                             f"({self.t0 - self.started:.1f} s after the demo started)")
                self.t0 = min(self.t0, self.cam_t0[cam])
        if len(self.cam_t0) == len(ds.cameras):
            spread = max(self.cam_t0.values()) - min(self.cam_t0.values())
            self.say(f"   all {len(ds.cameras)} cameras play; they started within {spread:.2f} s of each other")
            self.write_state()

    def _scenario_over(self) -> None:
        ds, t = self.ds, self.scenario_t()
        if ds is not None and t is not None and t > ds.scenario.duration_s and not self._ended_said:
            self._ended_said = True
            self.say(f"   the scenario ended at t={ds.scenario.duration_s:g} s: the simulated cameras stop (their captures report "
                     "them offline); the system keeps running until Ctrl-C")

    def _alarm_done(self) -> bool:
        confirmed = self.follower.confirmed("fall") if self.follower else []
        return any(self.notified.get(s.event.alarm_id) for s in confirmed)

    # --------------------------------------------------------------- run
    def run(self, stop: threading.Event) -> int:
        """Run until ``stop`` is set, ``--duration`` passes or (``--exit-on-alarm``) the fall alarm is notified."""
        rc = 0
        try:
            if not self._start(stop):
                return 0
            deadline = self.started + self.opts.duration_s if self.opts.duration_s else None
            while not stop.is_set():
                self.sup.check()  # type: ignore[union-attr]
                self._probe_clock()
                self._scenario_over()
                if self.opts.exit_on_alarm and self._alarm_done():
                    self.say("the fall alarm was confirmed and notified: stopping (--exit-on-alarm)")
                    break
                if deadline is not None and time.time() >= deadline:
                    self.say(f"--duration {self.opts.duration_s:g} s is over: stopping")
                    rc = 1 if self.opts.exit_on_alarm else 0
                    break
                stop.wait(0.1)
            return rc
        except (DemoError, ScenarioError) as exc:
            self.say(f"eldercare demo: {exc}")
            return 2
        finally:
            self.shutdown()

    def shutdown(self) -> None:
        sup = self.sup
        if sup is None:
            return
        self.say("stopping: captures and tracker, then alarm and notify, then the router ...")
        began = time.monotonic()
        order = [[n for n in sup.children if n.startswith("capture-") or n == "tracker"], ["alarm", "notify"]]
        killed = []
        for names in order:
            killed += sup.stop([n for n in names if n in sup.children])
        if self.follower is not None:
            self.follower.close()
        if "router" in sup.children:
            killed += sup.stop(["router"], timeout_s=3.0)
        self.write_state()
        confirmed = self.follower.confirmed("fall") if self.follower else []
        self.say(f"stopped in {time.monotonic() - began:.1f} s{' (SIGKILL needed for ' + ', '.join(killed) + ')' if killed else ''}: "
                 f"{len(confirmed)} fall alarm(s) confirmed, {sum(self.notified.values())} console notification(s); "
                 f"logs in {self.ds.run_dir / 'logs'}")  # type: ignore[union-attr]
        self.sup = None


def port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


def write_json(path: Path, doc: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(doc, indent=2))
    os.replace(tmp, path)
