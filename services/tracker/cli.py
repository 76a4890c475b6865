"""``eldercare tracker``."""
from __future__ import annotations

from ..common.cli import load_site_or_exit, site_arg


def _run(args) -> int:
    from .service import TrackerService

    site = load_site_or_exit(args.site)
    try:
        site.room(args.room)
    except KeyError as exc:
        raise SystemExit(f"eldercare tracker: {exc.args[0]}")
    TrackerService(site, args.room, host=args.host, port=args.port).serve()
    return 0


def register(sub) -> None:
    p = sub.add_parser("tracker", help="track the people of one room in 3D from the masks of its cameras")
    site_arg(p)
    p.add_argument("--room", required=True, help="room id")
    p.add_argument("--host", default=None, help="HTTP address (default: services.tracker.host)")
    p.add_argument("--port", type=int, default=None, help="HTTP port (default: services.tracker.port + room index)")
    p.set_defaults(func=_run)
