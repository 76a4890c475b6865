"""``eldercare mqtt --site SITE.yaml [--host H] [--port N]``: run the Home Assistant bridge."""
from __future__ import annotations

import sys

from services.common.cli import load_site_or_exit, service_args, site_arg


def _run(args) -> int:
    from .service import MqttBridge

    site = load_site_or_exit(args.site)
    if not site.mqtt.enabled:
        print(f"{args.site}: mqtt.enabled is false: the Home Assistant bridge is off for site {site.site!r} "
              f"(set mqtt.enabled: true and mqtt.host, see docs/HOME_ASSISTANT.md)", file=sys.stderr)
        return 2
    try:
        bridge = MqttBridge(site, host=args.host, port=args.port)
    except ValueError as exc:
        print(f"{args.site}: {exc}", file=sys.stderr)
        return 2
    bridge.serve()
    return 0


def register(sub) -> None:
    p = sub.add_parser("mqtt", help="run the MQTT bridge: eldercare's rooms as Home Assistant devices (discovery, states, Acknowledge)")
    site_arg(p)
    service_args(p, "mqtt")
    p.set_defaults(func=_run)
