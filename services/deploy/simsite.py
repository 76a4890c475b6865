"""A simulated site as a compose project: ``make compose-demo`` and tests/docker run it in containers.

PROJECT/
  site/site.yaml                 the site: its rooms' cameras are ``sim://`` sources on the wall clock
  site/<room>.scenario.yaml      what each room's cameras film (looping)
  site/calibration/<room>-<cam>.yaml
  deploy/zenoh/                  the router configurations (copied from the checkout)
  deploy/secrets.env             the API token (and Twilio credentials, when given)
  docker-compose.yml             written by ``eldercare deploy compose`` (:mod:`services.deploy.cli`)

The cameras run in separate containers that start seconds apart; ``epoch`` (services.sim.source)
puts scenario time 0 at one wall-clock time for all of them, so they film one world, and a
restarted capture resumes where the world is. The fall scenario loops: an empty room for
``EMPTY_S`` or as long as asked (the stack starts meanwhile), then the resident comes in through the hall door,
falls, lies on the floor, gets up and leaves. Nothing here is an image: the simulated cameras
render inside the capture containers.
"""
from __future__ import annotations

import secrets
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from services.sim.export import site_document
from services.sim.scenario import load_scenario, scenario_from_dict
from services.sim.world import Simulation

EMPTY_S = 50.0  # the room is empty this long at the start of each cycle (by default)
ROUTER_PORT = 7447


def _room_of(name: str) -> dict:
    return load_scenario(name).model_dump(mode="json", exclude_none=True)["room"]


def fall_cycle(lie_s: float, empty_s: float = EMPTY_S, base: str = "fall-forward") -> dict:
    """``base``'s room: nobody for ``empty_s``, then in through the hall door, a fall, ``lie_s`` on the floor, up and out."""
    actions = [{"wait": {"until": empty_s}}, {"enter": {"door": "hall", "speed": 1.0}}, {"walk": {"to": [3.0, 2.0], "speed": 1.0}},
               {"turn": {"heading": 180}}, {"fall": {"direction": "forward", "duration": 0.9}}, {"lie": lie_s},
               {"get_up": 2.0}, {"walk": {"to": [4.8, 0.9], "speed": 1.0}}, {"leave": {"door": "hall", "speed": 1.0}}]
    person = {"id": "anna", "height": 1.68, "shirt": "red", "trousers": "navy", "hair": "hair-grey", "actions": actions}
    doc = {"name": "compose-fall", "description": "Empty room; Anna comes in, falls, lies on the floor, gets up and leaves.",
           "duration_s": 3600, "fps": 15, "room": _room_of(base), "people": [person]}
    doc["duration_s"] = round(events(doc)["left"] + 3.0, 1)
    return doc


def empty_room(base: str = "fall-forward") -> dict:
    return {"name": "compose-empty", "description": "Nobody here.", "duration_s": 60, "fps": 15, "room": _room_of(base), "people": []}


def events(scenario: dict) -> dict[str, float]:
    """Scenario time of each event (entered, fall_start, reached_floor, got_up, left) of one cycle."""
    sim = Simulation(scenario_from_dict(scenario, "scenario.yaml", Path(".")))
    return {e.kind: e.t for e in sim.events()}


@dataclass
class SimRoom:
    id: str
    scenario: dict
    cameras: list[str] = field(default_factory=lambda: ["cam1", "cam2", "cam3", "cam4"])


@dataclass
class SimProject:
    """What :func:`write` puts in a project directory (see the module docstring)."""

    rooms: list[SimRoom]
    epoch: float
    site_id: str = "simflat"
    dwell_s: float = 20.0
    offline_s: float = 120.0
    alarm_port: int = 8300
    notify_port: int = 8400
    contacts: list[dict] = field(default_factory=lambda: [{"id": "family", "name": "Family", "channels": ["console"]}])
    notify: dict = field(default_factory=lambda: {"dry_run": True})
    token: str = field(default_factory=lambda: secrets.token_hex(32))
    twilio_account_sid: str = ""
    twilio_auth_token: str = ""
    site_extra: dict = field(default_factory=dict)  # more top-level keys of the site file (e.g. reliability)


def site_doc(p: SimProject, site_dir: Path) -> dict:
    """The site file's content; writes each room's scenario and its cameras' calibrations into ``site_dir``."""
    rooms = []
    for room in p.rooms:
        scen = site_dir / f"{room.id}.scenario.yaml"
        scen.write_text(yaml.safe_dump(room.scenario, sort_keys=False))
        sim = Simulation(scenario_from_dict(room.scenario, str(scen), site_dir))
        calibs, sources = {}, {}
        for cid in room.cameras:
            calibs[cid] = f"calibration/{room.id}-{cid}.yaml"
            sim.camera(cid).save(site_dir / calibs[cid])
            sources[cid] = f"sim:///config/{scen.name}?loop=1&epoch={p.epoch:.3f}#{cid}"
        doc = site_document(sim.scenario, sources, calibs, site_id=p.site_id)["rooms"][0]
        doc["id"], doc["name"] = room.id, room.id.replace("-", " ").capitalize()
        doc["furniture"] = [{"id": f.id, "kind": f.kind, "min": list(f.min[:2]), "max": list(f.max[:2])} for f in sim.scenario.room.furniture]
        for cam in doc["cameras"]:
            cam["realtime"] = True
        rooms.append(doc)
    return {
        "site": p.site_id,
        "rooms": rooms,
        "bus": {"mode": "client", "connect": [f"tcp/zenoh:{ROUTER_PORT}"]},
        "services": {"capture": {"host": "0.0.0.0", "port": 8100}, "tracker": {"host": "0.0.0.0", "port": 8200},
                     "alarm": {"host": "0.0.0.0", "port": p.alarm_port}, "notify": {"host": "0.0.0.0", "port": p.notify_port}},
        "storage": {"data_dir": "/data"},
        "rules": {"fall": {"dwell_s": p.dwell_s}, "camera_offline": {"after_s": p.offline_s}, "inactivity": {"enabled": False}},
        "contacts": p.contacts,
        "escalation": {"step_timeout_s": 600, "max_rounds": 1},
        "notify": {"resident": "Anna", "alarm_api_url": f"http://alarm:{p.alarm_port}", **p.notify},
        **p.site_extra,
    }


def write(p: SimProject, project_dir: Path, checkout: Path) -> Path:
    """Write the project (not the compose file: ``eldercare deploy compose site/site.yaml``); returns the site file."""
    site_dir = project_dir / "site"
    (site_dir / "calibration").mkdir(parents=True, exist_ok=True)
    (project_dir / "deploy").mkdir(exist_ok=True)
    zenoh_dir = project_dir / "deploy" / "zenoh"
    if not zenoh_dir.exists():  # once: the router configurations are the box's to edit (PER BOX lines, tls/)
        shutil.copytree(checkout / "deploy" / "zenoh", zenoh_dir, ignore=shutil.ignore_patterns("tls"))
    site = site_dir / "site.yaml"
    tmp = site_dir / ".site.yaml.tmp"  # a container starting now reads the old file or the new one
    tmp.write_text(yaml.safe_dump(site_doc(p, site_dir), sort_keys=False))
    tmp.replace(site)
    env = project_dir / "deploy" / "secrets.env"
    env.write_text(f"ELDERCARE_API_TOKEN={p.token}\nELDERCARE_TWILIO_ACCOUNT_SID={p.twilio_account_sid}\n"
                   f"ELDERCARE_TWILIO_AUTH_TOKEN={p.twilio_auth_token}\nELDERCARE_WEBHOOK_SECRET=\n")
    env.chmod(0o600)
    return site
