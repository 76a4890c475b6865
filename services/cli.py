"""The ``eldercare`` command: one subcommand per service, plus tools.

Each package contributes its subcommands through a ``register(subparsers)`` function in its
own ``cli.py`` module, so this file only lists them.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

# (module, required): a package whose cli module is not written yet is skipped.
_COMMAND_MODULES = [
    "services.common.cli",
    "services.capture.cli",
    "services.tracker.cli",
    "services.alarm.cli",
    "services.notify.cli",
    "services.mqtt.cli",
    "services.sim.cli",
    "services.replay.cli",
    "services.deploy.cli",
    "services.demo.cli",
    "services.calibrate.cli",
]

DESCRIPTION = """\
eldercare: privacy-first fall detection with ordinary cameras.

Services (one process each, talking over Zenoh):
  capture   one per camera: reads the camera, publishes motion and colour masks (never images)
  tracker   one per room: fuses the masks of all cameras into 3D tracks of people
  alarm     one per site: fall and zone rules, staged alarms, history (SQLite), REST, dashboard
  notify    one per site: SMS, voice calls and webhooks with escalation and an outbox
  mqtt      one per site, when enabled: rooms, alarms and an Acknowledge button in Home Assistant
  router    a Zenoh router (the compose service zenoh of a box; development and the demo)
Tools:
  config    check a site file or print its JSON schema
  sim       render simulated scenarios (virtual cameras with ground truth)
  replay    run capture -> tracker -> alarm offline on recorded files
  demo      the whole system on this machine with simulated cameras
  calibrate cameras from a printed board and floor markers, with a quality report
"""


def build_parser(modules: list[str] = _COMMAND_MODULES) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="eldercare", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--log-level", default=os.environ.get("ELDERCARE_LOG_LEVEL", "INFO"), help="DEBUG, INFO, WARNING, ERROR (default INFO)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in modules:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from services.common.routercli import is_router_command
    from services.common.stopping import ROUTER_STOP_LIMIT_S, SERVICE_STOP_LIMIT_S, end_with_parent_from_env
    words = sys.argv[1:] if argv is None else argv
    end_with_parent_from_env(ROUTER_STOP_LIMIT_S if is_router_command(words) else SERVICE_STOP_LIMIT_S)  # a child of the demo
    # the router imports nothing of the services (OpenCV, NumPy): it is back seconds sooner after a restart
    parser = build_parser(["services.common.routercli"] if is_router_command(words) else _COMMAND_MODULES)
    args = parser.parse_args(words)
    logging.basicConfig(level=getattr(logging, str(args.log_level).upper(), logging.INFO),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
