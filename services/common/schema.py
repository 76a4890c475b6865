"""The messages the services exchange, and the in-process data the cores share.

Capture and tracker cores speak :class:`MaskFrame` and :class:`ColourModel` directly (that is
how ``eldercare replay`` and the tests run them); the services put the same data on the bus as
:class:`Masks` and :class:`ColourModels` messages.

Colour, privacy-first (see docs/PRIVACY.md):
- capture sends, with each motion mask, coarse HSV histograms of the *motion pixels* of each
  cell of a coarse grid (``cell_hist``), which the tracker uses to learn a new race's colour;
- the tracker publishes each race's colour model (HSV boxes) and, per camera, the image
  rectangle where the race's fittest individuals project (``roi``);
- capture applies every model to the frame and sends one binary colour mask per race, plus one
  HSV histogram of the person's pixels (moving or of its colour) inside that race's rectangle
  (``race_hist``) for re-learning.
"""
from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .config.reliability import MessageLimits
from .messages import DEFAULT_LIMITS, EPOCH_NS, DecodeError, Message, check_value, message

# HSV marginal histogram layout: 16 hue bins (OpenCV hue 0..179), 8 saturation, 8 value bins.
HIST_BINS = (16, 8, 8)
HIST_LEN = sum(HIST_BINS)
CAMERA_STATES = ("online", "offline", "reconnecting")
ALARM_STATES = ("suspected", "confirmed", "acknowledged", "resolved", "cancelled")
ALARM_KINDS = ("fall", "zone", "inactivity", "camera_offline", "not_watching")  # not_watching: services/alarm/watching.py


# --------------------------------------------------------------- mask packing
def pack_masks(masks: np.ndarray) -> bytes:
    """(..., H, W) bool -> zlib-compressed packed bits."""
    return zlib.compress(np.packbits(np.ascontiguousarray(masks, dtype=bool), axis=None).tobytes(), 6)


def inflate(blob: bytes, size: int, what: str) -> bytes:
    """zlib data that must inflate to exactly ``size`` bytes; never inflates more than that (bombs)."""
    z = zlib.decompressobj()
    try:
        raw = z.decompress(blob, size + 1)
    except zlib.error as exc:
        raise DecodeError(f"{what} is not zlib data: {exc}") from None
    if len(raw) != size or z.unconsumed_tail or not z.eof:
        more = " or more" if len(raw) > size or z.unconsumed_tail else ""
        raise DecodeError(f"{what} inflates to {len(raw)}{more} bytes, expected {size}")
    return raw


def unpack_masks(blob: bytes, shape: tuple[int, ...]) -> np.ndarray:
    n = int(np.prod(shape))
    raw = inflate(blob, (n + 7) // 8, f"mask blob (expected {n} bits for shape {shape})")
    return np.unpackbits(np.frombuffer(raw, np.uint8), count=n).astype(bool).reshape(shape)


MAX_ALARM_TRACKS = 64
COORD = (-1e4, 1e4)  # metres: any room coordinate or speed beyond is nonsense
TRACK_FIELDS: dict[str, tuple[Any, tuple[float, float] | None]] = {
    "id": (int, (-(2**62), 2**62)), "x": (float, COORD), "y": (float, COORD), "z": (float, COORD),
    "vx": (float, COORD), "vy": (float, COORD), "vz": (float, COORD), "fitness": (float, (-1e12, 1e12)),
    "colour": (str, None), "age_s": (float, (0.0, 1e10)), "cameras": (list[str], None), "merged_into": (int | None, (-(2**62), 2**62)),
}
BOX = (-(2**16), 2**16)
COLOUR_MODEL_FIELDS: dict[str, tuple[Any, tuple[float, float] | None]] = {
    "race": (int, (0, 2**31)), "boxes": (list[list[int]], (0, 255)), "roi": (dict[str, list[int]], BOX),
    "person": (dict[str, list[int]], BOX), "still": (bool, None), "travelled": (bool, None),
    "lying": (bool, None),
}


def check_typed(d: Any, spec: dict[str, tuple[Any, tuple[float, float] | None]], where: str, limits: MessageLimits,
                required: tuple[str, ...] = ()) -> None:
    """An object inside a message field: known keys typed and ranged, ``required`` present, unknown keys refused."""
    if not isinstance(d, dict):
        raise DecodeError(f"{where}: expected an object, got {type(d).__name__}")
    for k in d:
        if k not in spec:
            raise DecodeError(f"{where}: unexpected key {str(k)[:40]!r}")
    for k in required:
        if k not in d:
            raise DecodeError(f"{where}: missing {k!r}")
    for k, v in d.items():
        tp, rng = spec[k]
        check_value(v, tp, f"{where}.{k}", rng, min(limits.max_list, 64), limits)


# ----------------------------------------------------------- in-process data
@dataclass
class ColourModel:
    """A race's colour: HSV boxes (OpenCV ranges; hue may wrap: h_lo > h_hi) and per-camera ROIs.

    ``person``: per camera, the image box of the whole tracked person (floor to head), where
    capture must not heal start-up ghosts (someone standing still there is no ghost).  A
    confirmed race whose colour is not learned yet is sent with no boxes and only ``person``.
    ``still``: the race has not walked (upright, for the tracker's ``body.walked_frames``), or, sent
    with no boxes, walked only where it is (not ``travelled``, not walking now, not lying): it may
    have been born on a ghost, so capture's outline ghosts may heal under it (a race that walked is a person).
    ``travelled``: it walked somewhere (``body.travelled_m``): capture looks for the ghosts of its
    colours away from where it is (colour ghosts).
    ``lying``: the race is someone lying down (the tracker's body model): capture keeps outline ghosts out
    of their box whatever else claims it (a fallen person whose clothes match the floor is not healed away).
    """

    race: int
    boxes: list[tuple[int, int, int, int, int, int]]  # (h_lo, h_hi, s_lo, s_hi, v_lo, v_hi)
    roi: dict[str, tuple[int, int, int, int]] = field(default_factory=dict)  # camera -> (x0, y0, x1, y1)
    person: dict[str, tuple[int, int, int, int]] = field(default_factory=dict)  # camera -> (x0, y0, x1, y1)
    still: bool = False
    travelled: bool = False
    lying: bool = False

    def to_dict(self) -> dict:
        d = {"race": self.race, "boxes": [list(b) for b in self.boxes], "roi": {k: list(v) for k, v in self.roi.items()}}
        if self.person:
            d["person"] = {k: list(v) for k, v in self.person.items()}
        if self.still:
            d["still"] = True
        if self.travelled:
            d["travelled"] = True
        if self.lying:
            d["lying"] = True
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ColourModel":
        try:
            boxes = [tuple(int(x) for x in b) for b in d["boxes"]]
            roi = {str(k): tuple(int(x) for x in v) for k, v in d.get("roi", {}).items()}
            person = {str(k): tuple(int(x) for x in v) for k, v in d.get("person", {}).items()}
            race = int(d["race"])
            still = d.get("still", False)
            travelled = d.get("travelled", False)
            lying = d.get("lying", False)
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise DecodeError(f"colour model: {exc}") from None
        if any(len(b) != 6 for b in boxes) or any(len(r) != 4 for r in (*roi.values(), *person.values())):
            raise DecodeError("colour model: boxes need 6 values and rois 4")
        for name, flag in (("still", still), ("travelled", travelled), ("lying", lying)):
            if not isinstance(flag, bool):
                raise DecodeError(f"colour model: {name} must be true or false, got {flag!r}")
        return cls(race, boxes, roi, person, still, travelled, lying)  # type: ignore[arg-type]


@dataclass
class MaskFrame:
    """What the capture core makes of one frame (and all the tracker gets to see of it)."""

    camera: str
    t: float  # capture time, seconds (UTC epoch in services, scenario time in replay)
    seq: int
    motion: np.ndarray  # (H, W) bool
    cell_hist: np.ndarray  # (rows, cols, HIST_LEN) uint16: HSV marginals of motion pixels per cell
    colour: dict[int, np.ndarray] = field(default_factory=dict)  # race -> (H, W) bool
    race_hist: dict[int, np.ndarray] = field(default_factory=dict)  # race -> (HIST_LEN,) counts in its ROI
    race_cover: dict[int, float] = field(default_factory=dict)  # race -> fraction of the whole view matching its model
    greyscale: bool = False
    lighting_change: bool = False
    settling: bool = False  # capture is (re)learning its background: the motion mask is empty, not "nobody moves"
    ghosts: list[tuple[int, int, int, int]] = field(default_factory=list)  # x0, y0, x1, y1 of the blobs healed as ghosts in this frame
    room_colours: list[int] = field(default_factory=list)  # races whose colours are the room's on what would otherwise be a colour or outline ghost

    @property
    def shape(self) -> tuple[int, int]:
        return self.motion.shape  # type: ignore[return-value]


# ------------------------------------------------------------------ messages
@message
@dataclass
class Masks(Message):
    """capture -> tracker, one per processed frame (``.../cam/<camera>/masks``)."""

    KIND: ClassVar[str] = "masks"
    room: str = ""
    camera: str = ""
    width: int = 0
    height: int = 0
    motion: bytes = b""
    grid: list[int] = field(default_factory=lambda: [8, 6])  # cols, rows
    hist_cells: list[int] = field(default_factory=list)  # row-major indices of the cells sent
    hist: bytes = b""  # zlib uint16 (len(hist_cells), HIST_LEN)
    races: list[int] = field(default_factory=list)
    colour: bytes = b""  # packed (len(races), H, W) bool
    race_hist: list[list[int]] = field(default_factory=list)  # per race, HIST_LEN counts
    race_cover: list[float] = field(default_factory=list)  # per race, fraction of the view matching its model
    greyscale: bool = False
    lighting_change: bool = False
    settling: bool = False
    ghosts: list[list[int]] = field(default_factory=list)  # x0, y0, x1, y1 of each blob healed as a ghost (what was no one)
    room_colours: list[int] = field(default_factory=list)  # races whose colours are the room's on what would otherwise be a colour or outline ghost
    RANGES: ClassVar[dict[str, tuple[float, float]]] = {
        "width": (1, 4096), "height": (1, 4096), "grid": (1, 256), "hist_cells": (0, 65535), "races": (0, 2**31),
        "race_hist": (0, 2**32), "race_cover": (0.0, 1.0), "ghosts": (0, 4096), "room_colours": (0, 2**31)}
    CAPS: ClassVar[dict[str, str]] = {"races": "max_races", "race_hist": "max_races", "race_cover": "max_races", "room_colours": "max_races"}

    def validate(self, limits: MessageLimits = DEFAULT_LIMITS) -> None:
        if len(self.grid) != 2:
            raise DecodeError("masks: grid must be [cols, rows]")
        if len(self.race_hist) not in (0, len(self.races)) or any(len(h) != HIST_LEN for h in self.race_hist):
            raise DecodeError(f"masks: race_hist must have one histogram of {HIST_LEN} counts per race")
        if len(self.race_cover) not in (0, len(self.races)):
            raise DecodeError("masks: race_cover must have one value per race")
        if len(set(self.races)) != len(self.races):
            raise DecodeError("masks: a race is listed twice")
        if len(set(self.room_colours)) != len(self.room_colours):
            raise DecodeError("masks: a race is listed twice in room_colours")
        bits = self.width * self.height * (1 + len(self.races))
        if bits > limits.max_mask_bits:
            raise DecodeError(f"masks: {self.width}x{self.height} with {len(self.races)} races is {bits} mask bits "
                              f"(at most {limits.max_mask_bits}: reliability.messages.max_mask_bits)")
        for k, box in enumerate(self.ghosts):
            if len(box) != 4 or not (box[0] < box[2] <= self.width and box[1] < box[3] <= self.height):
                raise DecodeError(f"masks: ghosts[{k}] must be [x0, y0, x1, y1] with x0 < x1 <= width and y0 < y1 <= height, got {box}")
        cells = self.grid[0] * self.grid[1]
        if len(self.hist_cells) > cells or any(c >= cells for c in self.hist_cells):
            raise DecodeError("masks: histogram cells outside the grid")

    @classmethod
    def from_frame(cls, frame: MaskFrame, room: str, **header: Any) -> "Masks":
        rows, cols = frame.cell_hist.shape[:2]
        flat = frame.cell_hist.reshape(rows * cols, HIST_LEN)
        cells = np.flatnonzero(flat.sum(axis=1) > 0)
        races = sorted(frame.colour)
        h, w = frame.shape
        colour = pack_masks(np.stack([frame.colour[r] for r in races])) if races else b""
        return cls(
            room=room, camera=frame.camera, width=w, height=h, motion=pack_masks(frame.motion),
            grid=[cols, rows], hist_cells=cells.tolist(),
            hist=zlib.compress(flat[cells].astype("<u2").tobytes()) if len(cells) else b"",
            races=races, colour=colour,
            race_hist=[np.asarray(frame.race_hist.get(r, np.zeros(HIST_LEN)), dtype=int).tolist() for r in races] if frame.race_hist else [],
            race_cover=[round(float(frame.race_cover.get(r, 0.0)), 4) for r in races] if frame.race_cover else [],
            greyscale=frame.greyscale, lighting_change=frame.lighting_change, settling=frame.settling,
            ghosts=[list(map(int, b)) for b in frame.ghosts], room_colours=[int(r) for r in frame.room_colours],
            t_ns=int(frame.t * 1e9), seq=frame.seq, **header,
        )

    def to_frame(self) -> MaskFrame:
        cols, rows = self.grid
        hist = np.zeros((rows * cols, HIST_LEN), np.uint16)
        if self.hist_cells:
            raw = inflate(self.hist, len(self.hist_cells) * HIST_LEN * 2, "masks: histogram blob")
            vals = np.frombuffer(raw, "<u2")
            if max(self.hist_cells) >= rows * cols or min(self.hist_cells) < 0:
                raise DecodeError("masks: histogram table does not match its cells")
            hist[self.hist_cells] = vals.reshape(-1, HIST_LEN)
        shape = (self.height, self.width)
        colour = {}
        if self.races:
            stack = unpack_masks(self.colour, (len(self.races), *shape))
            colour = {r: stack[i] for i, r in enumerate(self.races)}
        race_hist = {r: np.asarray(h, dtype=np.float64) for r, h in zip(self.races, self.race_hist)}
        race_cover = {r: float(c) for r, c in zip(self.races, self.race_cover)}
        return MaskFrame(self.camera, self.t_ns / 1e9, self.seq, unpack_masks(self.motion, shape),
                         hist.reshape(rows, cols, HIST_LEN), colour, race_hist, race_cover, self.greyscale, self.lighting_change,
                         self.settling, [tuple(b) for b in self.ghosts], list(self.room_colours))


@message
@dataclass
class CameraState(Message):
    """capture -> all (``.../cam/<camera>/state``), on every change and every few seconds."""

    KIND: ClassVar[str] = "camera-state"
    room: str = ""
    camera: str = ""
    state: str = "offline"
    reason: str = ""
    fps: float = 0.0
    last_frame_age_s: float | None = None
    reconnects: int = 0
    RANGES: ClassVar[dict[str, tuple[float, float]]] = {"fps": (0.0, 1000.0), "last_frame_age_s": (0.0, 1e10), "reconnects": (0, 2**62)}

    def validate(self, limits: MessageLimits = DEFAULT_LIMITS) -> None:
        if self.state not in CAMERA_STATES:
            raise DecodeError(f"camera-state: state {self.state!r} is not one of {', '.join(CAMERA_STATES)}")


@message
@dataclass
class ColourModels(Message):
    """tracker -> capture (``.../<room>/colour``): the colour models of the room's live races."""

    KIND: ClassVar[str] = "colour-models"
    room: str = ""
    races: list[dict] = field(default_factory=list)

    CAPS: ClassVar[dict[str, str]] = {"races": "max_races"}

    def models(self) -> list[ColourModel]:
        return [ColourModel.from_dict(d) for d in self.races]

    def validate(self, limits: MessageLimits = DEFAULT_LIMITS) -> None:
        for i, d in enumerate(self.races):
            check_typed(d, COLOUR_MODEL_FIELDS, f"colour-models: races[{i}]", limits, required=("race", "boxes"))
        self.models()


@dataclass
class Track:
    """One tracked person in one iteration (room coordinates, metres)."""

    id: int
    x: float
    y: float
    z: float
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    fitness: float = 0.0
    colour: str = "#808080"  # learned colour for display, "#rrggbb"
    age_s: float = 0.0
    cameras: list[str] = field(default_factory=list)
    merged_into: int | None = None  # lost tracks only: the track it merged into (the same person)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if d["merged_into"] is None:
            del d["merged_into"]
        for k in ("x", "y", "z", "vx", "vy", "vz", "fitness", "age_s"):
            d[k] = round(float(d[k]), 4)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Track":
        try:
            return cls(**{f.name: d[f.name] for f in dataclasses.fields(cls) if f.name in d})
        except TypeError as exc:
            raise DecodeError(f"track: {exc}") from None


@message
@dataclass
class Tracks(Message):
    """tracker -> alarm (``.../<room>/tracks``), every iteration.

    ``lost`` lists the tracks that died in this iteration with their last state, so the alarm
    service can keep a fall alarm running for a person lost near the floor; a track that merged
    into another one (two races on one person) is lost with ``merged_into`` set to the one that
    goes on following that person.
    """

    KIND: ClassVar[str] = "tracks"
    room: str = ""
    iteration: int = 0
    tracks: list[dict] = field(default_factory=list)
    lost: list[dict] = field(default_factory=list)
    RANGES: ClassVar[dict[str, tuple[float, float]]] = {"iteration": (0, 2**62)}
    CAPS: ClassVar[dict[str, str]] = {"tracks": "max_tracks", "lost": "max_tracks"}

    def validate(self, limits: MessageLimits = DEFAULT_LIMITS) -> None:
        for what, items in (("tracks", self.tracks), ("lost", self.lost)):
            for i, d in enumerate(items):
                check_typed(d, TRACK_FIELDS, f"tracks: {what}[{i}]", limits, required=("id", "x", "y", "z"))

    def track_list(self) -> list[Track]:
        return [Track.from_dict(d) for d in self.tracks]

    def lost_list(self) -> list[Track]:
        return [Track.from_dict(d) for d in self.lost]


@message
@dataclass
class AlarmEvent(Message):
    """alarm -> notify, dashboard (``.../<room>/alarms/<alarm-id>``): one state change of one alarm."""

    KIND: ClassVar[str] = "alarm"
    alarm_id: str = ""
    room: str = ""
    kind: str = "fall"
    state: str = "suspected"
    reason: str = ""
    track_id: int | None = None
    track_ids: list[int] = field(default_factory=list)  # fall alarms: every track that carried it, in order
    x: float | None = None
    y: float | None = None
    z: float | None = None
    started_ns: int = 0  # when the situation began (e.g. reached the floor)
    person: str | None = None  # display name, if known
    zone: str | None = None
    camera: str | None = None
    RANGES: ClassVar[dict[str, tuple[float, float]]] = {
        "started_ns": EPOCH_NS, "x": (-1e4, 1e4), "y": (-1e4, 1e4), "z": (-1e4, 1e4), "track_id": (-(2**62), 2**62),
        "track_ids": (-(2**62), 2**62)}
    CAPS: ClassVar[dict[str, str]] = {"track_ids": "max_tracks"}

    def validate(self, limits: MessageLimits = DEFAULT_LIMITS) -> None:
        track_ids = getattr(self, "track_ids", None)  # the fall rewrite adds it: an optional list of at most 64 ints
        if track_ids is not None:
            check_value(track_ids, list[int], "alarm: field 'track_ids'", self.RANGES["track_ids"], MAX_ALARM_TRACKS, limits)
        if self.state not in ALARM_STATES:
            raise DecodeError(f"alarm: state {self.state!r} is not one of {', '.join(ALARM_STATES)}")
        if self.kind not in ALARM_KINDS:
            raise DecodeError(f"alarm: kind {self.kind!r} is not one of {', '.join(ALARM_KINDS)}")
        if not self.alarm_id or len(self.alarm_id) > 200:
            raise DecodeError("alarm: alarm_id must be 1 to 200 characters")
