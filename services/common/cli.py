"""``eldercare config …`` (and ``eldercare router``, from :mod:`services.common.routercli`)."""
from __future__ import annotations

import argparse
import json
import sys

from .config import ConfigError, Site, load_site


def site_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", required=True, metavar="SITE.yaml", help="site configuration file")


def service_args(parser: argparse.ArgumentParser, service: str, database: str | None = None, per: str | None = None) -> None:
    """``--host``, ``--port`` (and ``--data-dir`` for a service with a database) of a service command;
    ``per``: what the instance is one of (``camera``, ``room``), whose index offsets the port."""
    offset = f" + the {per}'s index in the site" if per else ""
    parser.add_argument("--host", default=None, help=f"HTTP bind address (default: services.{service}.host of the site)")
    parser.add_argument("--port", type=int, default=None, help=f"HTTP port (default: services.{service}.port of the site{offset})")
    if database:
        parser.add_argument("--data-dir", default=None, metavar="DIR", help=f"directory of {database} (default: storage.data_dir of the site)")


def serve_or_exit(site_path: str, make) -> int:
    """Build a service with ``make()`` and serve it; an unknown room or camera (KeyError from the
    site) is a one-line message naming the site file, exit 2."""
    try:
        service = make()
    except KeyError as exc:
        print(f"{site_path}: {exc.args[0]}", file=sys.stderr)
        return 2
    service.serve()
    return 0


def load_site_or_exit(path: str) -> Site:
    """Load a site file; on errors print them all (with their paths) and exit 2."""
    try:
        return load_site(path)
    except ConfigError as exc:
        print(f"{exc.source}: invalid site configuration:", file=sys.stderr)
        for line in exc.errors:
            print(f"  {line}", file=sys.stderr)
        raise SystemExit(2)


def _check(args) -> int:
    try:
        site = load_site(args.file)
    except ConfigError as exc:
        print(f"{exc.source}: {len(exc.errors)} error(s)")
        for line in exc.errors:
            print(f"  {line}")
        return 1
    cams = sum(len(r.cameras) for r in site.rooms)
    print(f"{args.file}: OK (site {site.site}: {len(site.rooms)} room(s), {cams} camera(s), {len(site.contacts)} contact(s))")
    for line in site.untold():  # valid, but notify will not be ready
        print(f"  WARNING {line}")
    return 0


def _schema(args) -> int:
    print(json.dumps(Site.model_json_schema(), indent=2))
    return 0


def register(sub) -> None:
    p = sub.add_parser("config", help="check a site file or print the JSON schema of site files")
    csub = p.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    c = csub.add_parser("check", help="validate a site file; prints every error with its path, exits 1 on errors")
    c.add_argument("file", metavar="SITE.yaml")
    c.set_defaults(func=_check)
    s = csub.add_parser("schema", help="print the JSON schema of site files")
    s.set_defaults(func=_schema)

    from .routercli import register as register_router
    register_router(sub)
