"""``eldercare router``: the Zenoh router of a box (the compose service ``zenoh``) or of a development machine.

Kept apart from the other commands and light on imports (zenoh only, no OpenCV or NumPy): the
router is what every service waits for after a restart, so ``eldercare router`` parses its own
arguments before anything else is imported (services.cli.main) and starts in a fraction of the
time the services take.
"""
from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading

from .stopping import ROUTER_STOP_LIMIT_S, end_if_stop_hangs

log = logging.getLogger("eldercare.router")


def _router(args) -> int:
    if not args.config:
        from .bus import run_router
        run_router(args.listen)
        return 0
    import zenoh
    try:
        conf = zenoh.Config.from_file(args.config)
    except Exception as exc:  # zenoh raises ZError (unknown key, bad JSON5) or OSError: one line, exit 2
        print(f"{args.config}: not a usable Zenoh router configuration: {exc}", file=sys.stderr)
        return 2
    mode = json.loads(conf.get_json("mode"))
    if mode != "router":
        print(f"{args.config}: mode is {mode!r}; `eldercare router` runs a router (set mode: \"router\")", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):  # docker stop: close the session, exit 0
        signal.signal(sig, lambda *_: stop.set())
    try:
        session = zenoh.open(conf)
    except Exception as exc:  # e.g. a TLS file of the configuration missing, a port taken
        print(f"{args.config}: the Zenoh router cannot start: {exc}", file=sys.stderr)
        return 1
    with session:
        listen = json.loads(conf.get_json("listen/endpoints"))
        log.info("zenoh router (%s) listening on %s", args.config, ", ".join(listen if isinstance(listen, list) else [str(listen)]))
        stop.wait()
        end_if_stop_hangs(ROUTER_STOP_LIMIT_S)  # closing the session has at times not returned
    return 0


def register(sub) -> None:
    r = sub.add_parser("router", help="run a Zenoh router in this process (a box's compose service zenoh, development and the demo)")
    r.add_argument("--listen", nargs="+", default=["tcp/127.0.0.1:7447"], metavar="ENDPOINT")
    r.add_argument("--config", metavar="FILE", help="a zenohd configuration file (JSON5, e.g. deploy/zenoh/router.json5); "
                   "replaces --listen: the compose service zenoh runs `router --config /etc/zenoh/router.json5`")
    r.set_defaults(func=_router)


def is_router_command(argv: list[str]) -> bool:
    """Whether ``eldercare ARGV`` runs the router (global options first: ``--log-level X router ...``)."""
    i = 0
    while i < len(argv) and argv[i].startswith("-"):
        i += 1 if "=" in argv[i] or argv[i] in ("-h", "--help") else 2
    return i < len(argv) and argv[i] == "router"
