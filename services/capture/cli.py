"""``eldercare capture --site SITE.yaml --room ROOM --camera CAM [--port N]``."""
from __future__ import annotations

from services.common.cli import load_site_or_exit, serve_or_exit, service_args, site_arg


def _run(args) -> int:
    from .service import CaptureService

    site = load_site_or_exit(args.site)
    return serve_or_exit(args.site, lambda: CaptureService(site, args.room, args.camera, host=args.host, port=args.port))


def register(sub) -> None:
    p = sub.add_parser("capture", help="one camera: read it, publish motion and colour masks (never images)")
    site_arg(p)
    p.add_argument("--room", required=True, help="room id in the site file")
    p.add_argument("--camera", required=True, help="camera id in that room")
    service_args(p, "capture", per="camera")
    p.set_defaults(func=_run)
