"""Bus credentials and certificates of a site: ``eldercare deploy bus-secrets`` and ``eldercare deploy ca``.

``bus-secrets`` writes, for each box of the site (one box ``main`` unless ``--box`` says otherwise),
into ``OUT/<box>/`` and nowhere else (never the site file, never the compose file):

- ``passwords/<user>``: one random password per service instance (:mod:`services.common.buspolicy`),
  mode 0600; the service reads it as its secret ``bus_password`` with ``ELDERCARE_BUS_USER=<user>``;
- ``router/usrpwd.txt``: the router's user/password dictionary (``user:password`` lines), 0600;
- ``router/router.json5``: the router's configuration: listen endpoints, ``transport.auth.usrpwd``,
  the generated ``access_control`` (default deny) and, with several boxes, mutual TLS between the
  routers (the box that runs the site services is the hub; every other box dials it). 0600: a
  non-hub router's own password for the hub is in it.

Existing passwords are kept (adding a camera gives only the new service a new one); ``--rotate``
makes new ones for everybody. ``router/`` is the directory the compose router mounts at
``/etc/zenoh`` (``--router-dir``): the paths inside ``router.json5`` point there.

``ca`` makes the site's private CA (``OUT/ca/ca.pem`` and ``ca-key.pem``, which stays off the
boxes; kept unless ``--new-ca``) and, for each box, ``OUT/<box>/router/tls/{ca.pem,box.pem,box-key.pem}``:
a P-256 certificate with common name ``box-<name>`` (what the other routers' access control
names), for server and client authentication. It runs the ``openssl`` command (the
``cryptography`` package is not a dependency of eldercare).
"""
from __future__ import annotations

import json
import os
import re
import secrets
import shlex
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from services.common import buspolicy
from services.common.buspolicy import Box
from services.common.cli import load_site_or_exit
from services.common.config.site import Site

ROUTER_DIR = "/etc/zenoh"  # where the compose router mounts OUT/<box>/router
TLS_PORT = 7448
_USER = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class BusSecretsError(Exception):
    """The boxes asked for do not fit the site, or a file cannot be written; one line per problem."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("; ".join(problems))


@dataclass(frozen=True)
class Layout:
    """Where the routers listen and dial (defaults: the compose router of docs/DEPLOY.md)."""

    router_dir: str = ROUTER_DIR
    listen: tuple[str, ...] = ()  # default tcp/0.0.0.0:<port of the site's bus.connect>
    tls_listen: str = f"tls/0.0.0.0:{TLS_PORT}"  # the hub's listener for the other boxes
    hub_endpoint: str | None = None  # default tls/box-<hub>.home.arpa:7448


def parse_boxes(site: Site, specs: list[str] | None) -> list[Box]:
    """``--box NAME=ROOM,ROOM[,site]`` options as boxes; none: one box ``main`` with everything.

    Every room must be on exactly one box, and the site services (``site``: alarm, notify, mqtt)
    on exactly one; a single box without a list takes everything."""
    if not specs:
        return [buspolicy.one_box(site)]
    rooms = [r.id for r in site.rooms]
    boxes, problems = [], []
    for spec in specs:
        name, _, rest = spec.partition("=")
        if not _USER.match(name) or "." in name:
            problems.append(f"--box {spec}: box name {name!r} must be letters, digits, '_' or '-'")
            continue
        items = [i for i in rest.split(",") if i] if rest else (rooms + ["site"] if len(specs) == 1 else [])
        if not items:
            problems.append(f"--box {spec}: say which rooms run there (NAME=ROOM,ROOM; add 'site' for alarm and notify)")
        bad = [i for i in items if i != "site" and i not in rooms]
        if bad:
            problems.append(f"--box {spec}: no room {', '.join(bad)} in site {site.site} (rooms: {', '.join(rooms)})")
        boxes.append(Box(name, tuple(i for i in items if i != "site"), "site" in items))
    names = [b.name for b in boxes]
    if len(set(names)) != len(names):
        problems.append(f"--box: a box name is repeated ({', '.join(names)})")
    for r in rooms:
        n = sum(r in b.rooms for b in boxes)
        if n != 1:
            problems.append(f"room {r} is on {n} boxes; every room must be on exactly one (--box NAME=...,{r})")
    if sum(b.site_services for b in boxes) != 1:
        problems.append("exactly one box must run the site services (alarm, notify): add ',site' to its --box")
    if problems:
        raise BusSecretsError(problems)
    return boxes


def hub_of(boxes: list[Box]) -> Box:
    return next(b for b in boxes if b.site_services)


def _listen(site: Site, layout: Layout) -> list[str]:
    if layout.listen:
        return list(layout.listen)
    for e in site.bus.connect:
        m = re.match(r"^tcp/[^:]+:(\d+)$", e)
        if m:
            return [f"tcp/0.0.0.0:{m.group(1)}"]
    return ["tcp/0.0.0.0:7447"]


def router_config(site: Site, box: Box, boxes: list[Box], layout: Layout, own_password: str | None) -> dict:
    """The router configuration of ``box`` (``own_password``: its password at the hub, for a non-hub box)."""
    hub = hub_of(boxes)
    linked = [b for b in boxes if b is not box] if box is hub else [hub]
    d = layout.router_dir.replace("{box}", box.name).rstrip("/")
    usrpwd: dict = {"dictionary_file": f"{d}/usrpwd.txt"}
    conf: dict = {"mode": "router", "listen": {"endpoints": _listen(site, layout)}, "connect": {"endpoints": []},
                  "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
                  "adminspace": {"enabled": False}, "transport": {"auth": {"usrpwd": usrpwd}}}
    if len(boxes) > 1:
        conf["transport"]["link"] = {"tls": {
            "root_ca_certificate": f"{d}/tls/ca.pem", "enable_mtls": True, "verify_name_on_connect": True,
            "listen_certificate": f"{d}/tls/box.pem", "listen_private_key": f"{d}/tls/box-key.pem",
            "connect_certificate": f"{d}/tls/box.pem", "connect_private_key": f"{d}/tls/box-key.pem",
            "close_link_on_expiration": True}}
        if box is hub:
            conf["listen"]["endpoints"].append(layout.tls_listen)
        else:
            conf["connect"]["endpoints"] = [layout.hub_endpoint or f"tls/{hub.common_name}.home.arpa:{TLS_PORT}"]
            usrpwd.update(user=box.router_user, password=own_password)
    conf["access_control"] = buspolicy.access_control(buspolicy.identities(site, box),
                                                      [buspolicy.box_identity(site, b) for b in linked])
    return conf


def _write_secret(path: Path, text: str) -> None:
    """Write a file only its owner can read (created 0600, never world-readable for an instant)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.chmod(tmp, 0o600)
    os.replace(tmp, path)


def _password(path: Path, rotate: bool) -> str:
    if not rotate and path.is_file():
        old = path.read_text().strip()
        if len(old) >= 32 and ":" not in old:
            return old
    return secrets.token_urlsafe(32)


def write_bus_secrets(site: Site, out: Path, boxes: list[Box], layout: Layout = Layout(), rotate: bool = False,
                      header: str = "") -> list[Path]:
    """Write every box's passwords, dictionary and router configuration under ``out``; the files written."""
    hub = hub_of(boxes)
    written: list[Path] = []
    router_pw = {b.name: _password(out / hub.name / "router" / "boxes" / b.router_user, rotate) for b in boxes if b is not hub}
    for box in boxes:
        users = {i.user: _password(out / box.name / "passwords" / i.user, rotate) for i in buspolicy.identities(site, box)}
        for user, pw in users.items():
            _write_secret(out / box.name / "passwords" / user, pw + "\n")
            written.append(out / box.name / "passwords" / user)
        if box is hub:
            users.update({b.router_user: pw for b in boxes if b is not hub for pw in [router_pw[b.name]]})
            for b in boxes:
                if b is not hub:  # kept beside the hub's dictionary, so a rerun keeps the link's password
                    _write_secret(out / hub.name / "router" / "boxes" / b.router_user, router_pw[b.name] + "\n")
        rdir = out / box.name / "router"
        _write_secret(rdir / "usrpwd.txt", "".join(f"{u}:{p}\n" for u, p in users.items()))
        conf = router_config(site, box, boxes, layout, router_pw.get(box.name))
        _write_secret(rdir / "router.json5", header.replace("{box}", box.name) + json.dumps(conf, indent=2) + "\n")
        written += [rdir / "usrpwd.txt", rdir / "router.json5"]
    return written


def share_with_containers(out: Path, box: str) -> None:
    """Make ``out/<box>``'s passwords and router files readable by the containers' own user.

    The containers run as the image's ``eldercare`` user, whose uid the host user who ran the
    command does not share, and compose bind-mounts files with their host owner and mode. So the
    files the containers mount become 0644 and their directories 0755, while ``out`` itself
    becomes 0700: on the host only its owner (and root) can reach any of them; inside a container
    only the files mounted into it exist (its own password; the router's directory for the router)."""
    os.chmod(out, 0o700)
    for d in (out / box, out / box / "passwords", out / box / "router", out / box / "router" / "tls"):
        if d.is_dir():
            os.chmod(d, 0o755)
            for f in d.iterdir():
                if f.is_file() and not f.name.startswith("."):
                    os.chmod(f, 0o644)


# ------------------------------------------------------------------------------------------- CA
def _openssl(*args: str, cwd: Path) -> None:
    if not shutil.which("openssl"):
        raise BusSecretsError(["the openssl command is needed to make certificates (Debian/Ubuntu: apt install openssl)"])
    proc = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        raise BusSecretsError([f"openssl {args[0]} failed: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else proc.returncode}"])


def write_ca(out: Path, boxes: list[Box], sans: list[str] = (), new_ca: bool = False, days: int = 825) -> list[Path]:
    """The site's CA (kept unless ``new_ca``) and a fresh certificate per box; the files written."""
    ca_dir = out / "ca"
    ca_dir.mkdir(parents=True, exist_ok=True)
    os.chmod(ca_dir, 0o700)
    ca, ca_key = ca_dir / "ca.pem", ca_dir / "ca-key.pem"
    written = []
    if new_ca or not (ca.is_file() and ca_key.is_file()):
        _openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-days", "3650",
                 "-subj", "/CN=eldercare-site-ca", "-addext", "basicConstraints=critical,CA:TRUE",
                 "-addext", "keyUsage=critical,keyCertSign,cRLSign", "-keyout", str(ca_key), "-out", str(ca), cwd=ca_dir)
        os.chmod(ca_key, 0o600)
        written += [ca, ca_key]
    for box in boxes:
        tls = out / box.name / "router" / "tls"
        tls.mkdir(parents=True, exist_ok=True)
        names = [f"DNS:{box.common_name}.home.arpa", *sans]
        with tempfile.TemporaryDirectory() as tmp:
            t = Path(tmp)
            (t / "ext.cnf").write_text(f"subjectAltName={','.join(names)}\nextendedKeyUsage=serverAuth,clientAuth\n"
                                       "basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\n")
            _openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-subj", f"/CN={box.common_name}",
                     "-keyout", "key.pem", "-out", "box.csr", cwd=t)
            _openssl("x509", "-req", "-in", "box.csr", "-CA", str(ca), "-CAkey", str(ca_key), "-set_serial",
                     str(secrets.randbits(63)), "-days", str(days), "-extfile", "ext.cnf", "-out", "box.pem", cwd=t)
            _write_secret(tls / "box-key.pem", (t / "key.pem").read_text())
            shutil.copyfile(t / "box.pem", tls / "box.pem")
        shutil.copyfile(ca, tls / "ca.pem")
        written += [tls / "ca.pem", tls / "box.pem", tls / "box-key.pem"]
    return written


# ------------------------------------------------------------------------------------------ CLI
def _words(args, *extra: str) -> str:
    words = ["eldercare", "deploy", args.deploy_command, args.site, "--out", args.out, *extra]
    for b in args.box or ():
        words += ["--box", b]
    return shlex.join(words)


def out_problem(site_file: str, out: str) -> str | None:
    """Why ``out`` cannot hold secrets: inside the site file's directory, which every container mounts."""
    site_dir, target = Path(site_file).resolve().parent, Path(out).resolve()
    if target == site_dir or target.is_relative_to(site_dir):
        return (f"--out {out} is inside the site file's directory {site_dir}, which every container mounts: "
                "every service could read every password; choose a directory beside it (e.g. deploy/bus)")
    return None


def refused(args, what: str, problems: list[str]) -> int:
    print(f"{args.site}: cannot {what}:", file=sys.stderr)
    for line in problems:
        print(f"  {line}", file=sys.stderr)
    return 2


def _bus_secrets(args) -> int:
    site = load_site_or_exit(args.site)
    if out_problem(args.site, args.out):
        return refused(args, "write the bus secrets", [out_problem(args.site, args.out)])
    layout = Layout(router_dir=args.router_dir, listen=tuple(args.listen or ()), tls_listen=args.tls_listen,
                    hub_endpoint=args.hub_endpoint)
    try:
        boxes = parse_boxes(site, args.box)
        header = (f"// Zenoh router of box {{box}} of site {site.site}: generated by `{_words(args)}`.\n"
                  "// Do not edit: run the command again (after a change of the site file, or with --rotate).\n")
        files = write_bus_secrets(site, Path(args.out), boxes, layout, rotate=args.rotate, header=header)
    except (BusSecretsError, OSError) as exc:
        return refused(args, "write the bus secrets", getattr(exc, "problems", [str(exc)]))
    for box in boxes:
        users = [i.user for i in buspolicy.identities(site, box)]
        print(f"{Path(args.out) / box.name}: {len(users)} bus user(s) ({', '.join(users)}), router/router.json5, router/usrpwd.txt",
              file=sys.stderr)
    if len(boxes) > 1 and not all((Path(args.out) / b.name / "router" / "tls" / "box.pem").is_file() for b in boxes):
        print(f"note: the routers link over mutual TLS: run `eldercare deploy ca {args.site} --out {args.out}"
              + "".join(f" --box {b}" for b in args.box) + "` for their certificates", file=sys.stderr)
    return 0 if files else 2


def _ca(args) -> int:
    site = load_site_or_exit(args.site)
    if out_problem(args.site, args.out):
        return refused(args, "make the certificates", [out_problem(args.site, args.out)])
    try:
        boxes = parse_boxes(site, args.box)
        files = write_ca(Path(args.out), boxes, sans=[s for v in args.san or () for s in v.split(",") if s], new_ca=args.new_ca,
                         days=args.days)
    except (BusSecretsError, OSError) as exc:
        return refused(args, "make the certificates", getattr(exc, "problems", [str(exc)]))
    for f in files:
        print(f"wrote {f}", file=sys.stderr)
    print(f"keep {Path(args.out) / 'ca' / 'ca-key.pem'} off the boxes (it signs new box certificates)", file=sys.stderr)
    return 0


def register(dsub) -> None:
    """``eldercare deploy bus-secrets`` and ``eldercare deploy ca`` (subcommands of ``deploy``)."""
    box_help = ("a box of the site and the rooms whose capture and tracker run there, 'site' for alarm and notify "
                "(repeat per box; default: one box 'main' with everything)")
    b = dsub.add_parser("bus-secrets", help="per-service bus passwords, the router's user dictionary and its access control (Zenoh)")
    b.add_argument("site", metavar="SITE.yaml", help="site configuration file")
    b.add_argument("--out", required=True, metavar="DIR", help="write OUT/<box>/passwords/<user> and OUT/<box>/router/ here (never the site's directory)")
    b.add_argument("--box", action="append", metavar="NAME=ROOM,...[,site]", help=box_help)
    b.add_argument("--router-dir", default=ROUTER_DIR, metavar="PATH", help="where the router sees OUT/<box>/router; {box} is replaced by the box name (default %(default)s, the compose mount)")
    b.add_argument("--listen", action="append", metavar="ENDPOINT", help="the router's endpoints for the box's services (default tcp/0.0.0.0:<port of bus.connect>)")
    b.add_argument("--tls-listen", default=f"tls/0.0.0.0:{TLS_PORT}", metavar="ENDPOINT", help="several boxes: the hub's endpoint for the other boxes (default %(default)s)")
    b.add_argument("--hub-endpoint", metavar="ENDPOINT", help=f"several boxes: where the other boxes dial the hub (default tls/box-<hub>.home.arpa:{TLS_PORT})")
    b.add_argument("--rotate", action="store_true", help="new passwords for every user (default: keep the existing ones)")
    b.set_defaults(func=_bus_secrets)
    c = dsub.add_parser("ca", help="a private CA for the site and a certificate per box, for routers linked over mutual TLS (openssl)")
    c.add_argument("site", metavar="SITE.yaml", help="site configuration file")
    c.add_argument("--out", required=True, metavar="DIR", help="OUT/ca/ (the CA; keep its key off the boxes) and OUT/<box>/router/tls/")
    c.add_argument("--box", action="append", metavar="NAME=ROOM,...[,site]", help=box_help)
    c.add_argument("--san", action="append", metavar="DNS:NAME,IP:ADDR", help="more subjectAltName entries for every box certificate (default only DNS:box-<name>.home.arpa)")
    c.add_argument("--days", type=int, default=825, help="validity of the box certificates (default %(default)s)")
    c.add_argument("--new-ca", action="store_true", help="make a new CA even if OUT/ca has one (every box then needs its new certificate)")
    c.set_defaults(func=_ca)
