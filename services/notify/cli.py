"""``eldercare notify --site SITE.yaml [--host H] [--port N] [--data-dir DIR]``."""
from __future__ import annotations

import sys

from services.common.cli import load_site_or_exit, service_args, site_arg


def _run(args) -> int:
    from .service import NotifyService
    from .texts import check_templates

    site = load_site_or_exit(args.site)
    errors = check_templates(site.notify.languages)
    if errors:
        print(f"{args.site}: invalid site configuration:", file=sys.stderr)
        for line in errors:
            print(f"  {line}", file=sys.stderr)
        return 2
    NotifyService(site, host=args.host, port=args.port, data_dir=args.data_dir).serve()
    return 0


def register(sub) -> None:
    p = sub.add_parser("notify", help="SMS, voice calls and webhooks for alarms, with escalation and an outbox")
    site_arg(p)
    service_args(p, "notify", "outbox.db")
    p.set_defaults(func=_run)
