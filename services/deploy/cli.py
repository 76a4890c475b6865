"""``eldercare deploy compose SITE.yaml [--out FILE] [--image NAME] [--secrets env|files]``."""
from __future__ import annotations

import shlex
import sys
from pathlib import Path

from services.common.cli import load_site_or_exit

from .bussecrets import register as register_bus
from .compose import DEFAULT_IMAGE, ComposeError, Options, compose, relative, render, warnings


def _words(args, site_file: str, opts: Options) -> list[str]:
    """The command line that reproduces this output (for the file's header)."""
    words = ["eldercare", "deploy", "compose", site_file]
    if args.out:
        words += ["--out", args.out]
    if opts.image != DEFAULT_IMAGE:
        words += ["--image", opts.image]
    if opts.secrets != "env":
        words += ["--secrets", opts.secrets]
    if opts.router_config != Options.router_config:
        words += ["--router-config", opts.router_config]
    for port in opts.publish_router:
        words += ["--publish-router", str(port)]
    if opts.publish_address:
        words += ["--publish-address", opts.publish_address]
    if opts.rooms:
        words += ["--rooms", *opts.rooms]
    if not opts.site_services:
        words.append("--no-site-services")
    return words


def _compose(args) -> int:
    site = load_site_or_exit(args.site)
    out = Path(args.out) if args.out else None
    project_dir = out.parent if out else Path.cwd()
    site_file = relative(Path(args.site), project_dir)
    opts = Options(image=args.image, secrets=args.secrets, router_config=relative(Path(args.router_config), project_dir),
                   publish_router=tuple(args.publish_router), publish_address=args.publish_address, rooms=tuple(args.rooms) if args.rooms else None,
                   site_services=not args.no_site_services)
    try:
        doc = compose(site, site_file, opts)
    except ComposeError as exc:
        print(f"{args.site}: cannot run under docker compose:", file=sys.stderr)
        for line in exc.problems:
            print(f"  {line}", file=sys.stderr)
        return 2
    for line in warnings(site, str(Path(site_file).parent), opts):
        print(f"warning: {line}", file=sys.stderr)
    words = _words(args, site_file, opts)
    text = render(doc, shlex.join(words))
    if out:
        out.write_text(text)
        n = len(doc["services"]) - 1
        print(f"{out}: {n} eldercare service(s) and the router for site {site.site}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def _demo(args) -> int:
    """Write the compose demo's project (services.deploy.simsite) and its compose file."""
    import time

    from . import simsite
    out = Path(args.dir)
    if args.dwell <= 0:
        print(f"--dwell {args.dwell}: expected a positive number of seconds", file=sys.stderr)
        return 2
    checkout = Path(__file__).resolve().parents[2]
    if not (checkout / "deploy" / "zenoh" / "router.json5").exists():
        print(f"{checkout}: not an eldercare checkout (deploy/zenoh/router.json5 missing); run from a clone", file=sys.stderr)
        return 2
    project = simsite.SimProject([simsite.SimRoom("living", simsite.fall_cycle(args.dwell + 30.0))], time.time(),
                                 site_id="demo", dwell_s=args.dwell)
    site_file = simsite.write(project, out, checkout)
    opts = Options(image=args.image, publish_address="127.0.0.1")
    doc = compose(load_site_or_exit(str(site_file)), "site/site.yaml", opts)
    (out / "docker-compose.yml").write_text(render(doc, shlex.join(["eldercare", "deploy", "demo", args.dir, "--image", args.image])))
    cycle = project.rooms[0].scenario["duration_s"]
    print(f"{out}: the demo project (one room, 4 simulated cameras; a fall every {cycle:.0f} s, confirmed after {args.dwell:g} s on the floor)\n"
          f"  cd {out} && docker compose up -d --no-build     # image {args.image}: make compose-demo builds it\n"
          f"  dashboard: http://127.0.0.1:{project.alarm_port}/  (API token in {out}/deploy/secrets.env)\n"
          f"  notifications: docker compose logs -f notify", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("deploy", help="deployment files for a site (docker compose)")
    dsub = p.add_subparsers(dest="deploy_command", metavar="ACTION", required=True)
    c = dsub.add_parser("compose", help="write the docker compose file of a site: router, one capture per camera, one tracker per room, alarm, notify")
    c.add_argument("site", metavar="SITE.yaml", help="site configuration file")
    c.add_argument("--out", metavar="FILE", help="write here (default: standard output); paths in it are relative to its directory")
    c.add_argument("--image", default=DEFAULT_IMAGE, metavar="NAME", help=f"image of the eldercare services, built from deploy/Dockerfile (default {DEFAULT_IMAGE})")
    c.add_argument("--secrets", choices=("env", "files"), default="env",
                   help="env: alarm and notify read deploy/secrets.env; files: Docker secrets from deploy/secrets/<name> (default env)")
    c.add_argument("--router-config", default=Options.router_config, metavar="FILE",
                   help="Zenoh router configuration; its directory is mounted at /etc/zenoh (default %(default)s; linked boxes: router-tls.json5)")
    c.add_argument("--publish-router", type=int, action="append", default=[], metavar="PORT",
                   help="publish this router port on the host, for the routers of other boxes (e.g. 7448, TLS)")
    c.add_argument("--publish-address", metavar="ADDRESS",
                   help="host address the published ports bind (default: every interface; 127.0.0.1: only this box, e.g. behind a reverse proxy)")
    c.add_argument("--rooms", nargs="+", metavar="ROOM", help="run only these rooms' capture and tracker services on this box (default: all)")
    c.add_argument("--no-site-services", action="store_true", help="run no alarm and notify here (another box of the site runs them)")
    c.set_defaults(func=_compose)
    d = dsub.add_parser("demo", help="write a compose project of a simulated flat (make compose-demo): the demo in containers")
    d.add_argument("dir", metavar="DIR", help="project directory to write (site/, deploy/, docker-compose.yml)")
    d.add_argument("--image", default=DEFAULT_IMAGE, metavar="NAME", help=f"image of the services (default {DEFAULT_IMAGE})")
    d.add_argument("--dwell", type=float, default=20.0, metavar="S", help="seconds on the floor before the fall alarm is confirmed (default 20)")
    d.set_defaults(func=_demo)
    register_bus(dsub)  # bus-secrets, ca: services/deploy/bussecrets.py
