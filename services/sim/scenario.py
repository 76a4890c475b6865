"""Scenario files: a room, its cameras and lights, and people with timelines of actions.

A scenario is a YAML document validated by the pydantic models below (unknown keys are
errors, reported with their path).  ``load_scenario("fall-forward")`` reads the library file
``services/sim/scenarios/fall-forward.yaml``; any other argument is a path.  The format is
documented key by key in docs/SIMULATOR.md.

Room frame: metres, z up, floor z = 0, room volume [0, X] x [0, Y] x [0, Z].  Walls are named
by compass: south y = 0, north y = Y, west x = 0, east x = X.  Colours are RGB in the file
(a name, ``#rrggbb`` or ``[r, g, b]``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BeforeValidator, Field, PrivateAttr, ValidationError, model_validator

from services.common.config import Bounds, Calibration, ConfigError, format_errors
from services.common.config.base import Model
from services.common.config.site import ID

LIBRARY = Path(__file__).resolve().parent / "scenarios"

Wall = Literal["north", "south", "east", "west"]

NAMED_COLOURS: dict[str, tuple[int, int, int]] = {
    "red": (200, 30, 35), "green": (40, 160, 60), "blue": (35, 70, 200), "yellow": (230, 200, 30),
    "orange": (235, 120, 25), "purple": (120, 45, 160), "magenta": (200, 40, 150), "cyan": (30, 180, 200),
    "pink": (235, 130, 170), "teal": (20, 130, 130), "navy": (25, 35, 90), "maroon": (110, 25, 35),
    "olive": (110, 110, 40), "brown": (110, 70, 40), "beige": (205, 190, 160), "white": (235, 235, 235),
    "grey": (128, 128, 128), "black": (25, 25, 28), "denim": (60, 80, 120),
    # skin and hair
    "skin-light": (235, 200, 175), "skin-medium": (200, 150, 115), "skin-dark": (120, 80, 60),
    "hair-black": (20, 18, 18), "hair-brown": (80, 50, 30), "hair-blond": (210, 180, 110), "hair-grey": (170, 170, 170),
}


def _colour(v):
    if isinstance(v, str):
        s = v.strip().lower()
        if s in NAMED_COLOURS:
            return NAMED_COLOURS[s]
        if s.startswith("#") and len(s) == 7:
            try:
                return tuple(int(s[i:i + 2], 16) for i in (1, 3, 5))
            except ValueError:
                pass
        raise ValueError(f"unknown colour {v!r}: use a name ({', '.join(sorted(NAMED_COLOURS))}), #rrggbb or [r, g, b]")
    if isinstance(v, (list, tuple)) and len(v) == 3 and all(isinstance(c, (int, float)) and 0 <= c <= 255 for c in v):
        return tuple(int(c) for c in v)
    raise ValueError("expected a colour: a name, #rrggbb or [r, g, b] with values 0-255")


Colour = Annotated[tuple[int, int, int], BeforeValidator(_colour)]
XY = tuple[float, float]
XYZ = tuple[float, float, float]


def _duration_shorthand(v):
    """``stand: 3`` means ``stand: {duration: 3}``."""
    return {"duration": v} if isinstance(v, (int, float)) and not isinstance(v, bool) else v


# ---------------------------------------------------------------------------------- room
class Furniture(Model):
    id: str = Field(pattern=ID)
    kind: Literal["sofa", "bed", "table", "chair", "wardrobe", "cabinet", "box"] = "box"
    min: XYZ = Field(description="Corner (x, y, z) of the box with the smallest coordinates; z is normally 0.")
    max: XYZ = Field(description="Opposite corner; max z is the seat / mattress / table-top height.")
    colour: Colour | None = Field(None, description="Default depends on kind.")
    back: Wall | None = Field(None, description="Sofa or chair: side with a backrest.")
    back_height: float = Field(0.4, gt=0.0, le=2.0, description="Backrest height above the seat.")

    @model_validator(mode="after")
    def _order(self) -> "Furniture":
        if any(a >= b for a, b in zip(self.min, self.max)):
            raise ValueError("min must be below max on every axis")
        return self

    @property
    def top(self) -> float:
        return self.max[2]


class Door(Model):
    id: str = Field(pattern=ID)
    wall: Wall
    at: float = Field(description="Centre of the door along its wall (x on north/south walls, y on east/west).")
    width: float = Field(0.9, gt=0.3, le=3.0)
    height: float = Field(2.0, gt=1.0, le=3.0)


class Floor(Model):
    texture: Literal["planks", "tiles", "carpet"] = "planks"
    colour: Colour = (150, 110, 75)


class RoomSpec(Model):
    size: XYZ = Field(description="(X, Y, Z) in metres: the room is [0, X] x [0, Y] x [0, Z].")
    floor: Floor = Floor()
    walls: Colour = (215, 210, 195)
    ceiling: Colour = (240, 240, 240)
    furniture: list[Furniture] = Field(default_factory=list)
    doors: list[Door] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check(self) -> "RoomSpec":
        X, Y, Z = self.size
        if min(self.size) < 1.0 or max(self.size) > 30.0 or Z < 2.0:
            raise ValueError("size: expected each side 1-30 m and a ceiling of at least 2 m")
        for what, ids in (("furniture", [f.id for f in self.furniture]), ("door", [d.id for d in self.doors])):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise ValueError(f"{what} ids must be unique (repeated: {', '.join(dup)})")
        for f in self.furniture:
            if any(lo < 0 for lo in f.min) or f.max[0] > X or f.max[1] > Y or f.max[2] > Z:
                raise ValueError(f"furniture {f.id!r} is not inside the room")
        for d in self.doors:
            length = X if d.wall in ("north", "south") else Y
            if d.at - d.width / 2 < 0 or d.at + d.width / 2 > length or d.height > Z:
                raise ValueError(f"door {d.id!r} does not fit in the {d.wall} wall")
        return self

    def furniture_by_id(self, fid: str) -> Furniture | None:
        return next((f for f in self.furniture if f.id == fid), None)

    def door_by_id(self, did: str) -> Door | None:
        return next((d for d in self.doors if d.id == did), None)


# ------------------------------------------------------------------------------ cameras
class Window(Model):
    start: float = Field(ge=0.0, description="Seconds from the scenario start.")
    end: float

    @model_validator(mode="after")
    def _order(self) -> "Window":
        if self.end <= self.start:
            raise ValueError("end must be after start")
        return self


class SimCamera(Model):
    id: str = Field(pattern=ID)
    position: XYZ | None = Field(None, description="Optical centre (with look_at).")
    look_at: XYZ | None = None
    hfov: float = Field(85.0, gt=20.0, lt=160.0, description="Horizontal field of view in degrees (with position/look_at).")
    calibration: Calibration | None = Field(None, description="Full calibration instead of position/look_at (file or inline, as in site files).")
    resolution: tuple[int, int] = (320, 240)
    mode: Literal["colour", "grey", "ir"] = Field("colour", description="grey: monochrome; ir: monochrome lit by its own illuminator (ignores room lights).")
    noise: float = Field(2.0, ge=0.0, le=50.0, description="Sensor noise, standard deviation in grey levels.")
    jpeg_quality: int | None = Field(None, ge=5, le=100, description="Compress each frame with JPEG at this quality (artefacts).")
    gain: float = Field(1.0, gt=0.0, le=4.0, description="Exposure: image brightness multiplier.")
    failures: list[Window] = Field(default_factory=list, description="Time windows in which the camera delivers no frames.")

    @model_validator(mode="after")
    def _one_form(self) -> "SimCamera":
        placed = self.position is not None and self.look_at is not None
        if self.calibration is not None and (self.position is not None or self.look_at is not None):
            raise ValueError("give either calibration or position + look_at, not both")
        if self.calibration is None and not placed:
            raise ValueError("give position and look_at (or a calibration)")
        w, h = self.resolution
        if not (16 <= w <= 4096 and 16 <= h <= 4096):
            raise ValueError("resolution: expected (width, height) between 16 and 4096 pixels")
        return self

    @property
    def colour(self) -> bool:
        return self.mode == "colour"


def default_cameras(size: XYZ) -> list[SimCamera]:
    """Four cameras in the upper corners, 10 cm from the walls, looking at the room centre."""
    X, Y, Z = size
    h = min(2.4, Z - 0.1)
    target = (X / 2, Y / 2, 0.8)
    corners = [(0.1, 0.1), (X - 0.1, 0.1), (X - 0.1, Y - 0.1), (0.1, Y - 0.1)]
    return [SimCamera(id=f"cam{i + 1}", position=(x, y, h), look_at=target) for i, (x, y) in enumerate(corners)]


# ----------------------------------------------------------------------------- lighting
class Switch(Model):
    at: float = Field(ge=0.0, description="Time of the switch in seconds.")
    level: float = Field(ge=0.0, le=2.0, description="Ambient level after the switch (0 = dark).")
    ramp_s: float = Field(0.2, ge=0.0, le=60.0, description="Time the change takes.")


class Lighting(Model):
    ambient: float = Field(0.9, ge=0.0, le=2.0, description="Room light level at the start (1 = well lit).")
    direction: XYZ = Field((0.3, 0.2, -1.0), description="Direction in which the key light travels (from the ceiling down).")
    diffuse: float = Field(0.5, ge=0.0, le=1.0, description="Share of the light that comes from the key light (the rest is ambient).")
    drift: float = Field(0.0, ge=0.0, le=0.5, description="Slow brightness drift, relative amplitude (0.05 = +-5 %).")
    drift_period_s: float = Field(120.0, gt=0.0, description="Period of the drift.")
    switches: list[Switch] = Field(default_factory=list, description="Lights switched on/off at given times.")
    ir_level: float = Field(0.8, ge=0.0, le=2.0, description="Brightness seen by ir cameras (their own illuminator).")


# ------------------------------------------------------------------------------- people
class Start(Model):
    at: XY = Field(description="Position (x, y) at t = 0, standing.")
    heading: float = Field(0.0, description="Facing direction in degrees, counter-clockwise from +x.")


class DoorMove(Model):
    door: str
    speed: float = Field(1.0, gt=0.1, le=3.0, description="Walking speed in m/s.")


class Walk(Model):
    to: XY
    speed: float = Field(1.0, gt=0.1, le=3.0, description="m/s (slow 0.6, normal 1.0-1.3, brisk 1.6).")


class Hold(Model):
    duration: float = Field(ge=0.0, description="Seconds.")


def _one_of(a: str, b: str):
    """An after-validator: exactly one of the fields a and b is given."""
    def check(self):
        if (getattr(self, a) is None) == (getattr(self, b) is None):
            raise ValueError(f"give {a} or {b}")
        return self
    return model_validator(mode="after")(check)


class Wait(Model):
    duration: float | None = Field(None, ge=0.0)
    until: float | None = Field(None, ge=0.0, description="Wait until this scenario time instead.")
    _one = _one_of("duration", "until")


class Turn(Model):
    heading: float | None = Field(None, description="Absolute heading in degrees.")
    towards: XY | None = Field(None, description="Or turn to face this point.")
    duration: float | None = Field(None, gt=0.0, description="Default: at 180 degrees per second.")
    _one = _one_of("heading", "towards")


def _yaml_on(v):
    """YAML 1.1 reads a bare ``on:`` key as the boolean true; take it as the key ``on``."""
    return {("on" if k is True else k): x for k, x in v.items()} if isinstance(v, dict) else v


class OnFurniture(Model):
    """Sit or lie down on a piece of furniture, then stay for ``duration`` seconds."""

    _on = model_validator(mode="before")(classmethod(lambda cls, v: _yaml_on(v)))
    on: str = Field(description="Furniture id (sofa, chair, bed, ...).")
    duration: float = Field(0.0, ge=0.0, description="Time seated / lying after the transition.")


class Sit(OnFurniture):
    transition_s: float = Field(1.2, gt=0.2, le=5.0)


class Transition(Model):
    duration: float = Field(1.2, gt=0.2, le=20.0)


class Crouch(Model):
    style: Literal["crouch", "bend"] = Field("crouch", description="crouch: knees bent; bend: stooping from the hips.")
    hold: float = Field(2.0, ge=0.0, description="Time down, between going down and coming up.")
    down_s: float = Field(0.8, gt=0.2, le=5.0)
    up_s: float = Field(0.8, gt=0.2, le=5.0)


class LieDown(OnFurniture):
    transition_s: float = Field(2.5, gt=0.5, le=10.0)


class Fall(Model):
    direction: Literal["forward", "backward", "left", "right", "sideways"] = "forward"
    duration: float = Field(0.8, ge=0.5, le=1.5, description="Seconds from the start of the fall to the floor.")


class Action(Model):
    """One step of a person's timeline: exactly one key."""

    enter: DoorMove | None = None
    walk: Walk | None = None
    stand: Annotated[Hold, BeforeValidator(_duration_shorthand)] | None = None
    wait: Annotated[Wait, BeforeValidator(_duration_shorthand)] | None = None
    turn: Turn | None = None
    sit: Sit | None = None
    stand_up: Annotated[Transition, BeforeValidator(_duration_shorthand)] | None = None
    crouch: Crouch | None = None
    lie_down: LieDown | None = None
    fall: Fall | None = None
    lie: Annotated[Hold, BeforeValidator(_duration_shorthand)] | None = None
    get_up: Annotated[Transition, BeforeValidator(_duration_shorthand)] | None = None
    leave: DoorMove | None = None

    @model_validator(mode="before")
    @classmethod
    def _bare(cls, v):
        # "- stand_up" or "- get_up" without parameters
        return {v: {}} if isinstance(v, str) else v

    @model_validator(mode="after")
    def _exactly_one(self) -> "Action":
        given = [k for k in type(self).model_fields if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"an action has exactly one key (one of {', '.join(type(self).model_fields)}), got {given or 'none'}")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in type(self).model_fields if getattr(self, k) is not None)

    @property
    def params(self):
        return getattr(self, self.kind)


class Person(Model):
    id: str = Field(pattern=ID)
    height: float = Field(1.70, ge=1.0, le=2.2, description="Metres.")
    build: float = Field(1.0, ge=0.7, le=1.5, description="Girth: 0.8 slim, 1.0 average, 1.3 heavy.")
    shirt: Colour = NAMED_COLOURS["blue"]
    trousers: Colour = NAMED_COLOURS["denim"]
    skin: Colour = NAMED_COLOURS["skin-medium"]
    hair: Colour = NAMED_COLOURS["hair-brown"]
    shoes: Colour = NAMED_COLOURS["black"]
    start: Start | None = Field(None, description="Standing in the room at t = 0; omit when the first action is enter.")
    actions: list[Action] = Field(default_factory=list)


class Expectation(Model):
    """What the system should make of the scenario (for system tests); None: no claim."""

    fall_alarm: bool | None = Field(None, description="A fall alarm must (true) or must not (false) be raised.")
    alarm_cancelled: bool | None = Field(None, description="A pending fall alarm must be cancelled (person got up).")
    people: int | None = Field(None, ge=0, description="Most people in the room at once.")
    notes: str = ""


class Scenario(Model):
    name: str = ""
    description: str = ""
    duration_s: float = Field(gt=0.0, le=3600.0)
    fps: float = Field(15.0, gt=0.0, le=60.0, description="Frame rate of every camera.")
    room: RoomSpec
    cameras: list[SimCamera] | None = Field(None, description="Default: four corner cameras (cam1-cam4).")
    lighting: Lighting = Lighting()
    people: list[Person] = Field(default_factory=list)
    expect: Expectation = Expectation()

    _timelines: list = PrivateAttr(default_factory=list)
    _base_dir: Path = PrivateAttr(default=Path("."))

    @model_validator(mode="after")
    def _check(self) -> "Scenario":
        if self.cameras is None:
            self.__dict__["cameras"] = default_cameras(self.room.size)
        for what, ids in (("camera", self.camera_ids), ("person", [p.id for p in self.people])):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise ValueError(f"{what} ids must be unique (repeated: {', '.join(dup)})")
        X, Y, Z = self.room.size
        for ci, cam in enumerate(self.cameras):
            if cam.position is not None and not all(0 < p < s for p, s in zip(cam.position, (X, Y, Z))):
                raise ValueError(f"cameras[{ci}].position: {cam.position} is not inside the room")
        from .motion import TimelineError, compile_person  # needs the models above

        timelines = []
        for pi, person in enumerate(self.people):
            try:
                timelines.append(compile_person(person, self.room, self.duration_s))
            except TimelineError as exc:
                raise ValueError(f"people[{pi}].{exc.path}: {exc}") from None
        self._timelines = timelines
        return self

    @property
    def camera_ids(self) -> list[str]:
        return [c.id for c in self.cameras or []]

    @property
    def bounds(self) -> Bounds:
        return Bounds(min=(0.0, 0.0, 0.0), max=self.room.size)

    def sim_camera(self, camera_id: str) -> SimCamera:
        for c in self.cameras or []:
            if c.id == camera_id:
                return c
        raise KeyError(f"no camera {camera_id!r} in scenario {self.name!r} (cameras: {', '.join(self.camera_ids)})")


class ScenarioError(ConfigError, ValueError):
    """A scenario file is invalid; ``errors`` holds one ``path: message`` line per problem."""


def library() -> list[str]:
    """Names of the scenarios shipped in services/sim/scenarios/."""
    return sorted(p.stem for p in LIBRARY.glob("*.yaml"))


def resolve(path_or_name: str | Path) -> Path:
    """A bare name (no directory, no suffix) is a library scenario; anything else a path."""
    p = Path(path_or_name)
    if p.suffix == "" and p.parent == Path(".") and not p.exists():
        return LIBRARY / f"{p.name}.yaml"
    return p


def scenario_from_dict(data, source: str = "<scenario>", base_dir: Path | None = None) -> Scenario:
    if not isinstance(data, dict):
        raise ScenarioError(source, [f"(top level): expected a mapping of keys, got {type(data).__name__}"])
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        lines = [e.removeprefix("(top level): ") if e.startswith("(top level): people[") or e.startswith("(top level): cameras[") else e
                 for e in format_errors(exc)]
        raise ScenarioError(source, lines) from None
    scenario._base_dir = base_dir or Path(".")
    return scenario


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load a scenario from a library name (``fall-forward``) or a YAML path."""
    path = resolve(path_or_name)
    if not path.is_file():
        hint = f" (library scenarios: {', '.join(library())})" if path.parent == LIBRARY else ""
        raise ScenarioError(str(path_or_name), [f"scenario file not found: {path}{hint}"])
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "?"
        raise ScenarioError(str(path), [f"YAML syntax error at {where}: {getattr(exc, 'problem', exc)}"]) from None
    if isinstance(data, dict) and not data.get("name"):
        data["name"] = path.stem
    return scenario_from_dict(data, str(path), path.parent.resolve())
