"""``eldercare capture --site SITE.yaml --room ROOM --camera CAM [--port N]``."""
from __future__ import annotations

import sys

from services.common.cli import load_site_or_exit, site_arg


def _run(args) -> int:
    from .service import CaptureService

    site = load_site_or_exit(args.site)
    try:
        svc = CaptureService(site, args.room, args.camera, host=args.host, port=args.port)
    except KeyError as exc:
        print(f"{args.site}: {exc.args[0]}", file=sys.stderr)
        return 2
    svc.serve()
    return 0


def register(sub) -> None:
    p = sub.add_parser("capture", help="one camera: read it, publish motion and colour masks (never images)")
    site_arg(p)
    p.add_argument("--room", required=True, help="room id in the site file")
    p.add_argument("--camera", required=True, help="camera id in that room")
    p.add_argument("--host", default=None, help="HTTP host (default: services.capture.host of the site)")
    p.add_argument("--port", type=int, default=None, help="HTTP port (default: services.capture.port + the camera's index in the site)")
    p.set_defaults(func=_run)
