"""The demo's run directory: the scenario it plays, the cameras' calibrations and the site file.

RUN_DIR/
  scenario.yaml            the scenario the simulated cameras play (the chosen one, with the
                           demo's overrides: a subset of cameras, another frame rate)
  calibration/<cam>.yaml   OpenCV FileStorage calibration of each simulated camera (Camera.save)
  site.yaml                the site: one room, one ``sim://RUN_DIR/scenario.yaml?realtime=1#cam``
                           source per camera, a short fall dwell, one console contact, the bus
                           as a client of the demo's router on 127.0.0.1
  data/                    alarms.db and outbox.db
  secrets/api_token        the API token of this run (acknowledging alarms)
  bus/main/                the bus secrets, as ``eldercare deploy bus-secrets`` makes them for a box:
                           passwords/<user> (one per service, and ``operator`` for the demo's
                           follower) and router/router.json5 (user/password authentication and the
                           default-deny access control) that the demo's router runs
  logs/<service>.log       each process's output
  demo.json                what runs now: ports, pids, restarts (rewritten on every change)

Nothing here is an image: the simulated cameras render frames inside the capture processes.
"""
from __future__ import annotations

import os
import random
import secrets as pysecrets
import socket
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from services.common import buspolicy
from services.common.config import Room, Site, load_site
from services.deploy.bussecrets import Layout, write_bus_secrets
from services.sim.export import site_document
from services.sim.scenario import Scenario, load_scenario, scenario_from_dict
from services.sim.world import Simulation

SITE_ID = "demo"
ROOM_ID = "living"
DEFAULT_PORT_BASE = 8600


class DemoError(Exception):
    """The demo cannot start as asked; the message says why and what to do."""


@dataclass(frozen=True)
class Ports:
    """Loopback ports of one demo run."""

    router: int
    alarm: int
    notify: int
    tracker: int
    capture: dict[str, int]

    @property
    def router_endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.router}"

    def named(self) -> dict[str, int]:
        return {"router": self.router, "alarm": self.alarm, "notify": self.notify, "tracker": self.tracker,
                **{f"capture-{c}": p for c, p in self.capture.items()}}


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _ephemeral_low() -> int:
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def _free_port(taken: set[int]) -> int:
    """A free port below the kernel's ephemeral range: a port the OS hands out for port 0 can be
    taken, before our service binds it, by the source port of any outgoing connection (the
    services' own Zenoh sessions included)."""
    lo = _ephemeral_low()
    top = lo if lo > 12000 else 65536
    for port in random.sample(range(10000, top), 200):
        if port not in taken and _port_free(port):
            return port
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def choose_ports(base: int, cameras: list[str]) -> Ports:
    """``base`` 0: any free ports.  Otherwise router ``base``, alarm +1, notify +2, tracker +3, camera i +10+i."""
    if base == 0:
        taken: set[int] = set()
        ports = []
        for _ in range(4 + len(cameras)):
            p = _free_port(taken)
            taken.add(p)
            ports.append(p)
        return Ports(ports[0], ports[1], ports[2], ports[3], dict(zip(cameras, ports[4:])))
    if not 1024 <= base <= 65535 - 10 - len(cameras):
        raise DemoError(f"--port-base {base}: expected 0 (any free ports) or a port from 1024 to {65535 - 10 - len(cameras)}")
    ports = Ports(base, base + 1, base + 2, base + 3, {c: base + 10 + i for i, c in enumerate(cameras)})
    busy = [f"{name} {port}" for name, port in ports.named().items() if not _port_free(port)]
    if busy:
        raise DemoError(f"port(s) in use on 127.0.0.1: {', '.join(busy)} (another demo running?); "
                        f"choose other ports with --port-base N, or --port-base 0 for any free ones")
    return ports


@dataclass
class DemoSite:
    """What :func:`prepare` wrote, and the facts of the scenario the demo announces."""

    run_dir: Path
    site_path: Path
    scenario_path: Path
    scenario: Scenario
    site: Site
    ports: Ports
    api_token: str
    dwell_s: float
    events: list = field(default_factory=list)  # services.sim.world.Event

    @property
    def cameras(self) -> list[str]:
        return self.scenario.camera_ids

    def reached_floor(self) -> list[float]:
        """Scenario times at which someone reached the floor (a fall)."""
        return [e.t for e in self.events if e.kind == "reached_floor"]

    @property
    def bus_dir(self) -> Path:
        return self.run_dir / "bus"

    @property
    def router_config(self) -> Path:
        return self.bus_dir / "main" / "router" / "router.json5"

    def password_file(self, user: str) -> Path:
        return self.bus_dir / "main" / "passwords" / user

    def bus_env(self, service: str, instance: str = "main") -> dict[str, str]:
        """The environment that gives a service process its own bus user and password, as compose does."""
        user = buspolicy.user_of(service, instance)
        return {"ELDERCARE_BUS_USER": user, "ELDERCARE_BUS_PASSWORD_FILE": str(self.password_file(user))}

    def source(self, camera: str, start_s: float = 0.0) -> str:
        query = "realtime=1" + (f"&start={start_s:.3f}" if start_s > 0 else "")
        return f"sim://{self.scenario_path}?{query}#{camera}"


def demo_scenario(name: str, cameras: list[str] | None = None, fps: float | None = None) -> dict:
    """The chosen scenario as a document, with the demo's overrides (ScenarioError / DemoError name the problem)."""
    scenario = load_scenario(name)
    doc = scenario.model_dump(mode="json", exclude_none=True)
    doc["name"] = scenario.name
    if cameras:
        unknown = [c for c in cameras if c not in scenario.camera_ids]
        if unknown:
            raise DemoError(f"--cameras: no camera {', '.join(unknown)} in scenario {scenario.name!r} (cameras: {', '.join(scenario.camera_ids)})")
        doc["cameras"] = [c for c in doc["cameras"] if c["id"] in cameras]
    for cam in doc["cameras"]:  # the dumped scenario lives elsewhere: calibration files by absolute path
        calib = cam.get("calibration") or {}
        if calib.get("file") and not Path(calib["file"]).is_absolute():
            calib["file"] = str((scenario._base_dir / calib["file"]).resolve())
    if fps is not None:
        doc["fps"] = fps
    return doc


def site_doc(scenario: Scenario, sources: dict[str, str], calibrations: dict[str, str], ports: Ports, run_dir: Path,
             dwell_s: float, camera_offline_s: float | None = None) -> dict:
    """The demo's site file (see the module docstring)."""
    doc = site_document(scenario, sources, calibrations, site_id=SITE_ID)
    room = doc["rooms"][0]
    room["id"] = ROOM_ID
    room["name"] = "Living room"
    if "furniture" in Room.model_fields:  # footprints for the dashboard's map (sites may list furniture)
        room["furniture"] = [{"id": f.id, "kind": f.kind, "min": list(f.min[:2]), "max": list(f.max[:2])} for f in scenario.room.furniture]
    for cam in room["cameras"]:
        cam["realtime"] = True
    first_capture = min(ports.capture.values())
    doc.update({
        "bus": {"mode": "client", "connect": [ports.router_endpoint]},
        "services": {"capture": {"host": "127.0.0.1", "port": first_capture}, "tracker": {"host": "127.0.0.1", "port": ports.tracker},
                     "alarm": {"host": "127.0.0.1", "port": ports.alarm}, "notify": {"host": "127.0.0.1", "port": ports.notify}},
        "storage": {"data_dir": str(run_dir / "data")},
        "rules": {"fall": {"dwell_s": dwell_s}, **({"camera_offline": {"after_s": camera_offline_s}} if camera_offline_s else {})},
        "contacts": [{"id": "family", "name": "Family", "channels": ["console"]}],
        "notify": {"resident": "Anna", "dry_run": True},
    })
    return doc


def write_yaml(path: Path, doc: dict) -> None:
    """Write atomically: a service starting at this moment reads the old file or the new one, never half."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    os.replace(tmp, path)


def prepare(run_dir: str | Path, scenario: str = "fall-forward", dwell_s: float = 20.0, port_base: int = DEFAULT_PORT_BASE,
            cameras: list[str] | None = None, fps: float | None = None, camera_offline_s: float | None = None) -> DemoSite:
    """Write the run directory of a demo (see the module docstring) and check the site file loads."""
    if dwell_s <= 0:
        raise DemoError(f"--dwell {dwell_s}: expected a positive number of seconds")
    run_dir = Path(run_dir).resolve()
    for sub in ("calibration", "data", "logs", "secrets"):
        (run_dir / sub).mkdir(parents=True, exist_ok=True)
    scenario_path = run_dir / "scenario.yaml"
    sdoc = demo_scenario(scenario, cameras, fps)
    write_yaml(scenario_path, sdoc)
    played = scenario_from_dict(sdoc, str(scenario_path), run_dir)
    sim = Simulation(played)
    ids = played.camera_ids
    ports = choose_ports(port_base, ids)
    calibs = {}
    for cid in ids:
        calibs[cid] = f"calibration/{cid}.yaml"
        sim.camera(cid).save(run_dir / calibs[cid])
    token_file = run_dir / "secrets" / "api_token"
    if token_file.exists() and len(token_file.read_text().strip()) < 32:  # from before tokens needed 32 characters
        token_file.unlink()
    if not token_file.exists():
        fd = os.open(token_file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(pysecrets.token_urlsafe(32))
    ds = DemoSite(run_dir, run_dir / "site.yaml", scenario_path, played, None, ports, token_file.read_text().strip(),  # type: ignore[arg-type]
                  dwell_s, sim.events())
    write_yaml(ds.site_path, site_doc(played, {c: ds.source(c) for c in ids}, calibs, ports, run_dir, dwell_s, camera_offline_s))
    ds.site = load_site(ds.site_path)
    write_bus_secrets(ds.site, ds.bus_dir, [buspolicy.one_box(ds.site)],
                      Layout(router_dir=str(ds.bus_dir / "main" / "router"), listen=(ports.router_endpoint,)))
    return ds


def set_camera_start(ds: DemoSite, camera: str, start_s: float) -> None:
    """Make ``camera``'s source start at scenario time ``start_s`` (a capture restarted mid-scenario:
    the simulated camera went on playing while its capture process was down, as a real one would)."""
    doc = yaml.safe_load(ds.site_path.read_text())
    for cam in doc["rooms"][0]["cameras"]:
        if cam["id"] == camera:
            cam["source"] = ds.source(camera, start_s)
    write_yaml(ds.site_path, doc)
