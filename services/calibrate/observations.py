"""What ``calibrate extrinsics`` keeps for ``calibrate report``: numbers, never an image.

One JSON file per camera, ``<site dir>/calibration/<room>.<camera>.observations.json``: the
pixel coordinates of the marker corners and measured points the camera saw, the image size,
the markers file used, the intrinsics' quality and the extrinsics' checks.  A few dozen pixel
coordinates of paper markers say nothing about the room or the people in it.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import CalibrateError
from .extrinsics import Observation

FORMAT = "eldercare-calibration-observations"


def observations_path(site_path: str | Path, room: str, camera: str) -> Path:
    return Path(site_path).resolve().parent / "calibration" / f"{room}.{camera}.observations.json"


@dataclass
class Record:
    room: str
    camera: str
    observation: Observation
    markers_file: str | None = None  # as given, or relative to the site file's folder
    intrinsics: dict = field(default_factory=dict)  # file, rms_px, board, views_used
    extrinsics: dict = field(default_factory=dict)  # rms_px, flagged, checks
    unknown_markers: list[int] = field(default_factory=list)
    created: str = ""

    def to_json(self) -> dict:
        return {"format": FORMAT, "version": 1, "room": self.room, "camera": self.camera, "created": self.created,
                "markers_file": self.markers_file, "intrinsics": self.intrinsics, "extrinsics": self.extrinsics,
                "unknown_markers": self.unknown_markers, "observation": self.observation.to_json()}

    @classmethod
    def from_json(cls, d: dict) -> Record:
        return cls(d["room"], d["camera"], Observation.from_json(d["observation"]), d.get("markers_file"),
                   d.get("intrinsics", {}), d.get("extrinsics", {}), d.get("unknown_markers", []), d.get("created", ""))


def save_record(site_path: str | Path, record: Record) -> Path:
    path = observations_path(site_path, record.room, record.camera)
    path.parent.mkdir(parents=True, exist_ok=True)
    record.created = record.created or time.strftime("%Y-%m-%dT%H:%M:%S%z")
    if record.markers_file:
        mf = Path(record.markers_file).resolve()
        try:
            record.markers_file = os.path.relpath(mf, path.parent.parent)
        except ValueError:  # another drive
            record.markers_file = str(mf)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record.to_json(), indent=1))
    tmp.replace(path)
    return path


def load_record(site_path: str | Path, room: str, camera: str) -> Record | None:
    path = observations_path(site_path, room, camera)
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text())
        if d.get("format") != FORMAT:
            raise ValueError(f"format is {d.get('format')!r}, expected {FORMAT!r}")
        return Record.from_json(d)
    except (ValueError, KeyError, TypeError) as exc:
        raise CalibrateError(f"{path}: unreadable observations file ({exc}); run `eldercare calibrate extrinsics` "
                             f"for camera {camera} again", 2) from None


def markers_path(site_path: str | Path, record: Record) -> Path | None:
    if not record.markers_file:
        return None
    p = Path(record.markers_file)
    return p if p.is_absolute() else Path(site_path).resolve().parent / p
