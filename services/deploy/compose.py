"""The docker compose document of a site: one container per process the site needs.

A site file says how many rooms and cameras there are; this module turns it into the services
of ``docker compose``: the box's Zenoh router (``zenoh``: ``eldercare router --config``, the same
image and the same Zenoh release as every service), one ``capture-<room>-<camera>`` per camera,
one ``tracker-<room>`` per room, ``alarm`` and ``notify``.
Adding a room or a camera is a change of the site file and a regeneration, nothing else.

Pure: :func:`compose` maps a loaded site and a few options to a dict, :func:`render` to text;
the same inputs give the same bytes (the checked-in ``docker-compose.yml`` is kept in step with
``deploy/examples/site.yaml`` by a test).  Paths in the document are relative to the project
directory, the directory of the compose file (an eldercare checkout: ``deploy/...`` lives there).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Literal

import yaml

from services.common import buspolicy
from services.common.config import Site

ROUTER = "zenoh"  # service name, so the router is tcp/zenoh:7447 inside the compose network
ROUTER_DIR = "/etc/zenoh"
DEFAULT_IMAGE = "eldercare:0.1.0"
CONFIG_DIR = "/config"  # the site file's directory, read-only
DATA_DIR = "/data"  # a named volume per service with a database
SECRETS_OF = {  # which secrets a service reads (services.common.secrets)
    "alarm": ("api_token",),
    "notify": ("api_token", "twilio_account_sid", "twilio_auth_token", "webhook_secret"),
}
PUBLISHED = ("alarm", "notify")  # alarm: REST + dashboard; notify: Twilio callbacks
# exits 1 (with the reason on its last line) unless /readyz answers 200; the image has no curl
HEALTHCHECK = 'import urllib.request as u; u.urlopen("http://127.0.0.1:{port}/readyz", timeout=4)'
# the router has no HTTP port (no REST plugin): healthy while it accepts on the port the services dial
ROUTER_HEALTHCHECK = 'import socket; socket.create_connection(("127.0.0.1", {port}), timeout=4).close()'
_DEVICE = re.compile(r"^(?:v4l2://)?(/dev/video\d+)$|^(\d+)$")


class ComposeError(ValueError):
    """The site cannot run under docker compose as it is; ``problems`` holds one line each."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))


@dataclass(frozen=True)
class Options:
    image: str = DEFAULT_IMAGE
    secrets: Literal["env", "files"] = "env"  # env: one env file; files: Docker secrets, one file each
    env_file: str = "deploy/secrets.env"
    secrets_dir: str = "deploy/secrets"
    router_config: str = "deploy/zenoh/router.json5"  # without bus_dir: its directory is mounted at /etc/zenoh
    bus_dir: str | None = "deploy/bus"  # eldercare deploy bus-secrets output: per-service users, the router's ACL (None: no bus auth)
    box: str = "main"  # the box of bus_dir this compose file runs
    publish_router: tuple[int, ...] = ()  # router ports other boxes dial (docs/DEPLOY.md)
    publish_address: str | None = None  # host address of published ports (None: every interface)
    rooms: tuple[str, ...] | None = None  # the rooms this box runs (None: all)
    site_services: bool = True  # alarm and notify run on this box
    dockerfile: str = "deploy/Dockerfile"


@dataclass(frozen=True)
class Process:
    """One eldercare process of the site: its compose service name, command line and HTTP port."""

    name: str
    service: str  # capture | tracker | alarm | notify
    args: tuple[str, ...]
    port: int
    device: str | None = None  # a V4L2 camera the container needs
    instance: str = "main"  # capture: ROOM.CAMERA; tracker: ROOM

    @property
    def bus_user(self) -> str:
        """Its Zenoh user (services.common.buspolicy): ``capture.living.cam1``, ``tracker.living``, ``alarm``."""
        return buspolicy.user_of(self.service, self.instance)


def bind(path: str) -> str:
    """A relative bind-mount source as compose wants it (``./x``: a bare ``x`` names a volume)."""
    p = PurePosixPath(path)
    return str(p) if p.is_absolute() or str(p).startswith("..") else f"./{p}"


def relative(path: Path, project_dir: Path) -> str:
    return PurePosixPath(os.path.relpath(path.resolve(), project_dir.resolve())).as_posix()


def processes(site: Site, site_file_name: str, opts: Options = Options()) -> list[Process]:
    """The eldercare processes of this box, in a stable order: cameras, rooms, alarm, notify."""
    site_arg = ("--site", f"{CONFIG_DIR}/{site_file_name}")
    out: list[Process] = []
    ports = site.services
    rooms = [r for r in site.rooms if opts.rooms is None or r.id in opts.rooms]
    for room in rooms:
        for cam in room.cameras:
            port = ports.capture.port + site.instance_index(room.id, cam.id)
            m = _DEVICE.match(cam.source)
            device = (m.group(1) or f"/dev/video{m.group(2)}") if m else None
            out.append(Process(f"capture-{room.id}-{cam.id}".lower(), "capture",
                               ("capture", *site_arg, "--room", room.id, "--camera", cam.id, "--host", "0.0.0.0", "--port", str(port)),
                               port, device, f"{room.id}.{cam.id}"))
    for room in rooms:
        port = ports.tracker.port + site.instance_index(room.id)
        out.append(Process(f"tracker-{room.id}".lower(), "tracker",
                           ("tracker", *site_arg, "--room", room.id, "--host", "0.0.0.0", "--port", str(port)), port, instance=room.id))
    for name in ("alarm", "notify") if opts.site_services else ():
        port = getattr(ports, name).port
        out.append(Process(name, name, (name, *site_arg, "--host", "0.0.0.0", "--port", str(port), "--data-dir", DATA_DIR), port))
    return out


def check(site: Site, procs: list[Process], opts: Options = Options()) -> list[str]:
    """Why the site cannot run under compose (empty: it can)."""
    problems = []
    known = [r.id for r in site.rooms]
    unknown = [r for r in opts.rooms or () if r not in known]
    if unknown:
        problems.append(f"--rooms: no room {', '.join(map(repr, unknown))} in site {site.site!r} (rooms: {', '.join(known)})")
    if not procs:
        problems.append("nothing to run on this box: no rooms and no alarm/notify")
    if site.bus.mode != "client":
        problems.append(f"bus.mode: is {site.bus.mode!r}; under docker compose every service is a client of the router (set bus.mode: client)")
    if not any(re.match(rf"^[a-z-]+/{ROUTER}:\d+$", e) for e in site.bus.connect):
        problems.append(f"bus.connect: {site.bus.connect} does not name the compose router; add tcp/{ROUTER}:7447 "
                        f"(the router is the compose service {ROUTER!r})")
    seen: dict[str, str] = {}
    for p in procs:
        what = " ".join(p.args[3:7]) if p.service == "capture" else " ".join(p.args[3:5])
        if p.name in seen:
            problems.append(f"rooms: {seen[p.name]} and {what} both give the compose service name {p.name!r}; rename one of them")
        seen.setdefault(p.name, what)
    ports: dict[int, str] = {}
    for p in procs:
        if p.port in ports:
            problems.append(f"services: {p.name} and {ports[p.port]} would both listen on port {p.port}; spread services.*.port further apart")
        ports.setdefault(p.port, p.name)
    return problems


def warnings(site: Site, site_dir: str, opts: Options) -> list[str]:
    """What works but is probably not meant (printed, not fatal)."""
    out = []
    if opts.site_services and not site.notify.alarm_api_url:
        out.append(f"notify.alarm_api_url is not set, so notify calls the alarm service on its own loopback; inside compose "
                   f"the alarm service is http://alarm:{site.services.alarm.port} (keypad acknowledgements need it)")
    secrets_path = opts.env_file if opts.secrets == "env" else opts.secrets_dir
    if PurePosixPath(os.path.normpath(secrets_path)).is_relative_to(PurePosixPath(os.path.normpath(site_dir))) or site_dir == ".":
        out.append(f"{secrets_path} is inside the site's directory {site_dir}, which every container mounts at {CONFIG_DIR}; "
                   f"keep the site file in a directory of its own (e.g. deploy/site/site.yaml)")
    for room in site.rooms:
        for cam in room.cameras:
            src = cam.source
            if not (_DEVICE.match(src) or re.match(r"^(rtsp|rtsps|http|https|sim)://", src)):
                out.append(f"rooms.{room.id}.cameras.{cam.id}.source: {src!r} is read inside the container, where only "
                           f"{CONFIG_DIR} (the site directory) is mounted")
    return out


def _container(opts: Options, command: list[str], check: str) -> dict[str, Any]:
    """What every container of the box has: the one image, restarts, no privileges, a read-only
    root file system (writes go to the volumes, /data, and Docker's own /dev/shm), a healthcheck, and
    logs of bounded size (a flood of warnings, one per bad message, must not fill the disk the alarm
    store writes to: 3 files of 10 MB per container)."""
    return {
        "image": opts.image,
        "build": {"context": ".", "dockerfile": opts.dockerfile},
        "command": command,
        "restart": "unless-stopped",
        "init": True,
        "read_only": True,
        "environment": {"ELDERCARE_LOG_LEVEL": "INFO"},
        "healthcheck": {"test": ["CMD", "python", "-c", check],
                        "interval": "15s", "timeout": "5s", "retries": 3, "start_period": "30s"},
        "cap_drop": ["ALL"],
        "security_opt": ["no-new-privileges:true"],
        "logging": {"driver": "json-file", "options": {"max-size": "10m", "max-file": "3"}},
    }


def _published(opts: Options, port: int) -> str:
    return f"{opts.publish_address}:{port}:{port}" if opts.publish_address else f"{port}:{port}"


def _eldercare_service(p: Process, site_dir: str, opts: Options) -> dict[str, Any]:
    svc = _container(opts, list(p.args), HEALTHCHECK.format(port=p.port))
    svc["depends_on"] = {ROUTER: {"condition": "service_started"}}
    svc["volumes"] = [f"{bind(site_dir)}:{CONFIG_DIR}:ro"]
    if p.service in SECRETS_OF:
        svc["volumes"].append(f"{p.service}-data:{DATA_DIR}")
        if opts.secrets == "env":
            svc["env_file"] = [bind(opts.env_file)]
        else:
            svc["secrets"] = list(SECRETS_OF[p.service])
    if p.service in PUBLISHED:
        svc["ports"] = [_published(opts, p.port)]
    if p.device:
        svc["devices"] = [f"{p.device}:{p.device}"]
        svc["group_add"] = ["video"]
    if opts.bus_dir:
        svc["environment"]["ELDERCARE_BUS_USER"] = p.bus_user
        svc.setdefault("secrets", []).append({"source": bus_secret(p.bus_user), "target": "bus_password"})
    return svc


def bus_secret(user: str) -> str:
    """The compose secret that holds one bus user's password (target ``bus_password`` in its container)."""
    return f"bus-{user}"


def bus_users(doc: dict[str, Any]) -> list[str]:
    """The bus users whose passwords a compose document mounts (the inverse of :func:`bus_secret`)."""
    return [name.removeprefix("bus-") for name in doc.get("secrets", {}) if name.startswith("bus-")]


def bus_router_dir(opts: Options) -> str:
    """The box's router directory under ``bus_dir`` (mounted at /etc/zenoh)."""
    return f"{opts.bus_dir}/{opts.box}/router"


def _bus_secrets(procs: list[Process], opts: Options) -> dict[str, Any]:
    return {bus_secret(p.bus_user): {"file": bind(f"{opts.bus_dir}/{opts.box}/passwords/{p.bus_user}")} for p in procs}


def router_port(site: Site) -> int:
    """The router port the services dial (``bus.connect``: ``tcp/zenoh:PORT``)."""
    for e in site.bus.connect:
        m = re.match(rf"^[a-z-]+/{ROUTER}:(\d+)$", e)
        if m:
            return int(m.group(1))
    raise ComposeError([f"bus.connect: {site.bus.connect} does not name the compose router"])


MQTT_SECRETS = ("api_token", "mqtt_password")  # the bridge acknowledges through the alarm service; logs in to the broker


def _mqtt_bridge(site: Site, site_dir: str, site_file_name: str, procs: list[Process], opts: Options, doc: dict[str, Any]) -> None:
    """With ``mqtt.enabled``, the Home Assistant bridge (``eldercare mqtt``, docs/HOME_ASSISTANT.md) on the
    box that runs the site services: no database, its HTTP port (health only) not published."""
    if not (site.mqtt.enabled and opts.site_services):
        return
    port = site.services.mqtt.port
    clash = [p.name for p in procs if p.port == port]
    if clash:
        raise ComposeError([f"services: mqtt and {clash[0]} would both listen on port {port}; set services.mqtt.port to a free one"])
    args = ("mqtt", "--site", f"{CONFIG_DIR}/{site_file_name}", "--host", "0.0.0.0", "--port", str(port))
    proc = Process("mqtt", "mqtt", args, port)
    svc = _eldercare_service(proc, site_dir, opts)
    if opts.secrets == "env":
        svc["env_file"] = [bind(opts.env_file)]
    else:
        svc["secrets"] = [*MQTT_SECRETS, *svc.get("secrets", [])]
        doc.setdefault("secrets", {}).update({n: {"file": bind(f"{opts.secrets_dir}/{n}")} for n in MQTT_SECRETS})
    if opts.bus_dir:
        doc.setdefault("secrets", {}).update(_bus_secrets([proc], opts))
    doc["services"]["mqtt"] = svc


def compose(site: Site, site_file: str, opts: Options = Options()) -> dict[str, Any]:
    """The compose document; ``site_file`` is the site file's path relative to the project directory.

    Raises :class:`ComposeError` when the site cannot run under compose as it is.
    """
    site_path = PurePosixPath(site_file)
    site_dir = str(site_path.parent)
    procs = processes(site, site_path.name, opts)
    problems = check(site, procs, opts)
    if problems:
        raise ComposeError(problems)
    router_config = PurePosixPath(f"{bus_router_dir(opts)}/router.json5" if opts.bus_dir else opts.router_config)
    router = _container(opts, ["router", "--config", f"{ROUTER_DIR}/{router_config.name}"],
                        ROUTER_HEALTHCHECK.format(port=router_port(site)))
    router["healthcheck"]["start_period"] = "10s"
    router["volumes"] = [f"{bind(str(router_config.parent))}:{ROUTER_DIR}:ro"]
    if opts.publish_router:
        router["ports"] = [_published(opts, p) for p in opts.publish_router]
    services: dict[str, Any] = {ROUTER: router}
    for p in procs:
        services[p.name] = _eldercare_service(p, site_dir, opts)
    used = [p.service for p in procs if p.service in SECRETS_OF]
    doc: dict[str, Any] = {"services": services}
    if used:
        doc["volumes"] = {f"{s}-data": {} for s in used}
    if opts.secrets == "files" and used:
        names = sorted({n for s in used for n in SECRETS_OF[s]})
        doc["secrets"] = {n: {"file": bind(f"{opts.secrets_dir}/{n}")} for n in names}
    if opts.bus_dir:
        doc.setdefault("secrets", {}).update(_bus_secrets(procs, opts))
    _mqtt_bridge(site, site_dir, site_path.name, procs, opts, doc)
    return doc


class _Dumper(yaml.SafeDumper):
    """Block style, except lists of several scalars (commands) in flow style."""


def _list(dumper: yaml.SafeDumper, data: list):
    flow = len(data) > 1 and all(isinstance(x, (str, int)) for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _list)


def render(doc: dict[str, Any], command: str) -> str:
    head = (f"# Generated by `{command}`.\n"
            "# Do not edit: change the site file and generate again (docs/DEPLOY.md).\n")
    return head + yaml.dump(doc, Dumper=_Dumper, sort_keys=False, width=140, default_flow_style=False)
