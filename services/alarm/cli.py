"""``eldercare alarm --site SITE.yaml [--host H] [--port N] [--data-dir DIR]``: run the alarm service."""
from __future__ import annotations

from services.common.cli import load_site_or_exit, service_args, site_arg


def _run(args) -> int:
    from .service import AlarmService

    site = load_site_or_exit(args.site)
    AlarmService(site, host=args.host, port=args.port, data_dir=args.data_dir).serve()
    return 0


def register(sub) -> None:
    p = sub.add_parser("alarm", help="run the alarm service: fall, zone, inactivity and camera rules, history (SQLite), REST")
    site_arg(p)
    service_args(p, "alarm", "alarms.db")
    p.set_defaults(func=_run)
