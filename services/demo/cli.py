"""``eldercare demo``: the whole system on this machine, simulated cameras, a fall, console notifications."""
from __future__ import annotations

import signal
import threading
from pathlib import Path

from .site import DEFAULT_PORT_BASE


def _run(args) -> int:
    from .run import Demo, DemoOptions

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())  # Ctrl-C: stop everything in order, exit 0
    opts = DemoOptions(scenario=args.scenario, dwell_s=args.dwell, duration_s=args.duration, exit_on_alarm=args.exit_on_alarm,
                       port_base=args.port_base, run_dir=Path(args.run_dir) if args.run_dir else None, cameras=args.cameras,
                       fps=args.fps, browser=not args.no_browser, restart_delay_s=args.restart_delay,
                       camera_offline_s=args.camera_offline, verbose=args.verbose, log_level=args.log_level)
    return Demo(opts).run(stop)


def register(sub) -> None:
    p = sub.add_parser("demo", help="the whole system on this machine: simulated cameras playing a fall, console notifications, dashboard",
                       description="Run every service as a local process over Zenoh on 127.0.0.1 with simulated cameras playing a "
                                   "scenario in which someone falls; print the alarms and notifications as they happen. "
                                   "Ctrl-C stops everything. See docs/DEMO.md.")
    p.add_argument("--scenario", default="fall-forward", metavar="NAME", help="library scenario (`eldercare sim list`) or a scenario YAML path (default fall-forward)")
    p.add_argument("--dwell", type=float, default=20.0, metavar="S", help="seconds on the floor before a fall alarm is confirmed (default 20; a real site uses 60)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds (default: run until Ctrl-C)")
    p.add_argument("--exit-on-alarm", action="store_true", help="stop once a fall alarm is confirmed and notified (exit 1 if --duration ends first)")
    p.add_argument("--no-browser", action="store_true", help="do not open the dashboard in a web browser")
    p.add_argument("--port-base", type=int, default=DEFAULT_PORT_BASE, metavar="N",
                   help=f"router on N, alarm (dashboard) N+1, notify N+2, tracker N+3, camera i N+10+i (default {DEFAULT_PORT_BASE}; 0: any free ports)")
    p.add_argument("--run-dir", default=None, metavar="DIR", help="where the site, logs and databases go (default var/demo/<date-time>)")
    p.add_argument("--cameras", nargs="+", default=None, metavar="CAM", help="play only these cameras of the scenario (default: all)")
    p.add_argument("--fps", type=float, default=None, help="frame rate of the simulated cameras (default: the scenario's)")
    p.add_argument("--restart-delay", type=float, default=1.0, metavar="S", help="a process that dies is restarted after S seconds (default 1)")
    p.add_argument("--camera-offline", type=float, default=None, metavar="S", help="rules.camera_offline.after_s of the demo site (default: the site default)")
    p.add_argument("--verbose", action="store_true", help="show every line the services log (default: alarms, notifications, errors)")
    p.set_defaults(func=_run)
