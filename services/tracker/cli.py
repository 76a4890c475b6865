"""``eldercare tracker``."""
from __future__ import annotations

from ..common.cli import load_site_or_exit, serve_or_exit, service_args, site_arg


def _run(args) -> int:
    from .service import TrackerService

    site = load_site_or_exit(args.site)
    return serve_or_exit(args.site, lambda: TrackerService(site, args.room, host=args.host, port=args.port))


def register(sub) -> None:
    p = sub.add_parser("tracker", help="track the people of one room in 3D from the masks of its cameras")
    site_arg(p)
    p.add_argument("--room", required=True, help="room id")
    service_args(p, "tracker", per="room")
    p.set_defaults(func=_run)
