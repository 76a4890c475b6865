"""The site: one YAML file that describes rooms, cameras, rules, contacts and services."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from ..camera import Camera
from .base import Model
from .capture import BOOTSTRAP_SAMPLES, CaptureParams
from .mqtt import MqttConfig
from .notify import Contact, Escalation, NotifyConfig
from .reliability import Reliability
from .rules import Rules, Zone
from .tracker import TrackerParams

ID = r"^[A-Za-z0-9][A-Za-z0-9_-]*$"  # a key-expression chunk: no '@', '/', '*', '$', '?', '#'


class Calibration(Model):
    """Either ``file`` (OpenCV FileStorage YAML/JSON, relative to the site file) or the values inline."""

    file: str | None = None
    K: list[list[float]] | None = None
    dist: list[float] = Field(default_factory=list)
    rvec: list[float] | None = None
    tvec: list[float] | None = None
    image_size: tuple[int, int] | None = Field(None, description="(width, height) the calibration was made at.")

    @field_validator("K")
    @classmethod
    def _k(cls, v):
        if v is not None and (len(v) != 3 or any(len(row) != 3 for row in v)):
            raise ValueError("expected a 3x3 matrix")
        return v

    @field_validator("rvec", "tvec")
    @classmethod
    def _vec3(cls, v):
        if v is not None and len(v) != 3:
            raise ValueError("expected 3 values")
        return v

    @field_validator("dist")
    @classmethod
    def _dist(cls, v):
        if len(v) not in (0, 4, 5, 8, 12, 14):
            raise ValueError("expected 0, 4, 5, 8, 12 or 14 distortion coefficients (OpenCV order)")
        return v

    @model_validator(mode="after")
    def _one_form(self) -> "Calibration":
        inline = [n for n in ("K", "rvec", "tvec", "image_size") if getattr(self, n) is not None]
        if self.file and inline:
            raise ValueError(f"give either file or inline values, not both (inline: {', '.join(inline)})")
        if not self.file and len(inline) != 4:
            missing = [n for n in ("K", "rvec", "tvec", "image_size") if getattr(self, n) is None]
            raise ValueError(f"inline calibration needs K, rvec, tvec and image_size (missing: {', '.join(missing)})")
        return self

    def camera(self, base_dir: Path) -> Camera:
        if self.file:
            path = Path(self.file)
            return Camera.load(path if path.is_absolute() else base_dir / path)
        w, h = self.image_size  # type: ignore[misc]
        return Camera(self.K, self.dist, self.rvec, self.tvec, w, h)


class CameraConfig(Model):
    id: str = Field(pattern=ID)
    source: str = Field(description="rtsp://, http(s):// MJPEG, file path or file://, v4l2:///dev/videoN or an integer, sim://SCENARIO#camera.")
    resolution: tuple[int, int] = Field((320, 240), description="Processing resolution (width, height).")
    fps: float = Field(15.0, gt=0.0, le=120.0)
    colour: bool = Field(True, description="False for greyscale/IR cameras: no colour statistics or masks.")
    loop: bool = Field(False, description="File sources: start again at the end.")
    realtime: bool = Field(True, description="File and sim sources: pace frames at fps (False: as fast as possible).")
    calibration: Calibration
    capture: CaptureParams = Field(default_factory=CaptureParams, description="Motion, colour and watchdog parameters of this camera's capture service.")

    @field_validator("resolution")
    @classmethod
    def _res(cls, v):
        if v[0] < 16 or v[1] < 16 or v[0] > 4096 or v[1] > 4096:
            raise ValueError("expected (width, height) between 16 and 4096 pixels")
        return v

    @model_validator(mode="after")
    def _learning_bounds(self) -> "CameraConfig":
        # one re-learning must not count as a room that cannot be learnt: every lighting change would take it offline
        least = self.capture.min_learn_max_s(self.fps)
        if self.capture.learn_max_s < least:
            c = self.capture
            raise ValueError(f"capture.learn_max_s ({c.learn_max_s:g} s) must be at least one re-learning of the background at "
                             f"{self.fps:g} fps, bootstrap_s + learn_steady_s + {BOOTSTRAP_SAMPLES} frames ({c.bootstrap_s:g} + {c.learn_steady_s:g} + "
                             f"{BOOTSTRAP_SAMPLES / self.fps:.2g} = {least:.3g} s): every lighting change would take the camera offline")
        return self


class Bounds(Model):
    min: tuple[float, float, float] = Field(description="(xmin, ymin, zmin) in metres; zmin is normally 0, the floor.")
    max: tuple[float, float, float]

    @model_validator(mode="after")
    def _order(self) -> "Bounds":
        if any(a >= b for a, b in zip(self.min, self.max)):
            raise ValueError("min must be below max on every axis")
        return self


class Furniture(Model):
    """A piece of furniture as its footprint on the floor (drawn on the dashboard's map; the rules do not use it)."""

    id: str = Field(pattern=ID)
    kind: str | None = Field(None, max_length=40, description="What it is, for the map's label (sofa, bed, table ...).")
    min: tuple[float, float] = Field(description="Footprint corner (x, y) in room coordinates, metres.")
    max: tuple[float, float]

    @model_validator(mode="after")
    def _order(self) -> "Furniture":
        if self.min[0] >= self.max[0] or self.min[1] >= self.max[1]:
            raise ValueError("min must be below max in x and y")
        return self


class Room(Model):
    id: str = Field(pattern=ID)
    name: str | None = None
    bounds: Bounds
    cameras: list[CameraConfig] = Field(min_length=1)
    zones: list[Zone] = Field(default_factory=list)
    furniture: list[Furniture] = Field(default_factory=list, description="Furniture footprints, for the dashboard's map.")
    floor_height_m: float | None = Field(None, gt=0.0, description="Override of rules.fall.floor_height_m for this room.")
    tracker: TrackerParams = TrackerParams()

    @model_validator(mode="after")
    def _unique(self) -> "Room":
        ids = [c.id for c in self.cameras]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ValueError(f"camera ids must be unique in a room (repeated: {', '.join(dup)})")
        return self


class BusConfig(Model):
    mode: Literal["client", "peer"] = Field("client", description="client: connect to a Zenoh router (deployment); peer: loopback peers (embedded demo).")
    connect: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    listen: list[str] = Field(default_factory=list)
    multicast_scouting: bool = False
    user: str | None = Field(None, min_length=1, pattern=r"^[^:\s]+$", description="Zenoh user of this session (transport.auth.usrpwd); normally unset here (one site file serves every service) and given per service by ELDERCARE_BUS_USER (docs/DEPLOY.md, Bus security).")
    password_file: str | None = Field(None, min_length=1, description="File holding the bus user's password (default: the secret bus_password); for tools and tests, never the password itself.")
    passwords_dir: str | None = Field(None, min_length=1, description="Directory of password files named by bus user, as eldercare deploy bus-secrets writes them (OUT/<box>/passwords; relative to the site file): a service given no user (neither bus.user nor ELDERCARE_BUS_USER) speaks as its own instance's user (capture.<room>.<camera>, tracker.<room>, alarm, notify, mqtt) with the file of that name. For every service of a box on one host from one site file (eldercare demo, a systemd install); containers get ELDERCARE_BUS_USER and their own secret instead.")
    refused_after_s: float = Field(5.0, gt=0, description="A router that accepts TCP connections but has not let this session in for this long is reported in /readyz as refusing it (a wrong bus user or password), not as unreachable.")

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints(cls, v):
        for e in v:
            if not re.match(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/.+", e):
                raise ValueError(f"{e!r} is not a Zenoh endpoint such as tcp/127.0.0.1:7447")
        return v


class ServiceEndpoint(Model):
    host: str = "127.0.0.1"
    port: int = Field(ge=1, le=65535)


class Services(Model):
    """HTTP ports. capture and tracker run one instance per camera / room: instance i listens on port + i."""

    capture: ServiceEndpoint = ServiceEndpoint(port=8100)
    tracker: ServiceEndpoint = ServiceEndpoint(port=8200)
    alarm: ServiceEndpoint = ServiceEndpoint(port=8300)
    notify: ServiceEndpoint = ServiceEndpoint(port=8400)
    mqtt: ServiceEndpoint = ServiceEndpoint(port=8500)


class Storage(Model):
    data_dir: str = Field("var", description="Directory for the SQLite databases (relative to the working directory).")


class Site(Model):
    site: str = Field(pattern=ID, description="Site id, the second chunk of every key expression.")
    timezone: str = "UTC"
    bus: BusConfig = BusConfig()
    services: Services = Services()
    storage: Storage = Storage()
    rooms: list[Room] = Field(min_length=1)
    rules: Rules = Rules()
    contacts: list[Contact] = Field(default_factory=list)
    escalation: Escalation = Escalation()
    notify: NotifyConfig = NotifyConfig()
    mqtt: MqttConfig = Field(default_factory=MqttConfig, description="Home Assistant over MQTT (docs/HOME_ASSISTANT.md); off by default.")
    reliability: Reliability = Field(default_factory=Reliability, description="Message limits, HTTP hardening, supervision, room watching (docs/RELIABILITY.md).")

    # set by load_site, not part of the YAML
    _base_dir: Path = Path(".")

    @model_validator(mode="after")
    def _unique(self) -> "Site":
        for what, ids in (("room", [r.id for r in self.rooms]), ("contact", [c.id for c in self.contacts])):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise ValueError(f"{what} ids must be unique (repeated: {', '.join(dup)})")
        return self

    def untold(self) -> list[str]:
        """What in this site means nobody would be told of a fall or of a room nobody watches (the site
        is valid, but notify is not ready and ``eldercare config check`` warns)."""
        out = []
        if not self.contacts:
            out.append("contacts: none, so nobody would be told of a fall")
        for kind in ("fall", "not_watching"):
            if self.escalation.policies[kind].mode == "ignore":
                out.append(f"escalation.policies.{kind}.mode is ignore, so nobody would be told of "
                           + ("a fall" if kind == "fall" else "a room nobody watches"))
        return out

    def room(self, room_id: str) -> Room:
        for r in self.rooms:
            if r.id == room_id:
                return r
        raise KeyError(f"no room {room_id!r} in site {self.site!r} (rooms: {', '.join(r.id for r in self.rooms)})")

    def camera(self, room_id: str, camera_id: str) -> CameraConfig:
        room = self.room(room_id)
        for c in room.cameras:
            if c.id == camera_id:
                return c
        raise KeyError(f"no camera {camera_id!r} in room {room_id!r} (cameras: {', '.join(c.id for c in room.cameras)})")

    def camera_model(self, room_id: str, camera_id: str) -> Camera:
        """The calibrated camera at its processing resolution."""
        cfg = self.camera(room_id, camera_id)
        cam = cfg.calibration.camera(self._base_dir)
        return cam.scaled(*cfg.resolution) if (cam.width, cam.height) != tuple(cfg.resolution) else cam

    def instance_index(self, room_id: str, camera_id: str | None = None) -> int:
        """Index of a camera across the site (or of a room), used to offset HTTP ports."""
        if camera_id is None:
            return [r.id for r in self.rooms].index(room_id)
        pairs = [(r.id, c.id) for r in self.rooms for c in r.cameras]
        return pairs.index((room_id, camera_id))

    def floor_height(self, room_id: str) -> float:
        room = self.room(room_id)
        return room.floor_height_m if room.floor_height_m is not None else self.rules.fall.floor_height_m
