"""The markers file: where the installer put ArUco markers and measured points, in room coordinates.

```yaml
aruco:
  dictionary: DICT_4X4_50     # the dictionary the markers were printed from
  size: 0.18                  # side of the black square in metres (measure the print)
  markers:
    - {id: 0, center: [1.50, 1.20, 0.0]}             # flat on the floor, printed top edge towards +y
    - {id: 1, center: [3.00, 1.20, 0.0], yaw: 90}    # turned 90 degrees counterclockwise (seen from above)
    - {id: 2, corners: [[..], [..], [..], [..]]}     # or the 4 corners measured (top-left, top-right, bottom-right, bottom-left as printed)
points:                        # optional: tape-measured points with where each camera sees them (pixels)
  - {id: door-left, at: [5.0, 0.0, 0.0], pixels: {cam1: [612.5, 388.0]}}
```

Units are metres in the room frame (z up, floor z = 0).  Unknown keys are errors.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml
from pydantic import Field, ValidationError, model_validator

from ..common.config.base import Model
from ..common.config.loader import format_errors
from . import CalibrateError
from .boards import aruco_dictionary, dictionary_size, to_gray

XYZ = tuple[float, float, float]


class ArucoMarker(Model):
    id: int = Field(ge=0, description="Marker id in the dictionary.")
    center: XYZ | None = Field(None, description="Centre of the marker (metres); the marker lies flat, face up.")
    yaw: float = Field(0.0, description="Degrees counterclockwise seen from above; 0: the printed top edge faces +y.")
    corners: list[XYZ] | None = Field(None, min_length=4, max_length=4, description="The 4 corners measured instead: "
                                      "top-left, top-right, bottom-right, bottom-left as printed.")
    size: float | None = Field(None, gt=0.0, le=2.0, description="Side of this marker's black square, if not the set's size.")

    @model_validator(mode="after")
    def _one_form(self) -> ArucoMarker:
        if (self.center is None) == (self.corners is None):
            raise ValueError("give either center (with yaw) or corners")
        return self

    def frame(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t): marker frame (x right along the printed top edge, y towards the top edge, z out of the
        printed face) -> room."""
        if self.corners is None:
            a = np.radians(self.yaw)
            R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
            return R, np.asarray(self.center, dtype=np.float64)
        c = np.asarray(self.corners, dtype=np.float64)
        x = (c[1] - c[0]) + (c[2] - c[3])
        y = (c[0] - c[3]) + (c[1] - c[2])
        x /= np.linalg.norm(x)
        y -= (y @ x) * x
        y /= np.linalg.norm(y)
        return np.column_stack([x, y, np.cross(x, y)]), c.mean(axis=0)


class ArucoSet(Model):
    dictionary: str = Field("DICT_4X4_50", description="OpenCV predefined dictionary the markers come from.")
    size: float = Field(gt=0.0, le=2.0, description="Side of the black square in metres.")
    markers: list[ArucoMarker] = Field(min_length=1)


class MeasuredPoint(Model):
    id: str = Field(min_length=1, max_length=60)
    at: XYZ = Field(description="Room coordinates (metres).")
    pixels: dict[str, tuple[float, float]] = Field(default_factory=dict, description="Camera id -> (u, v) in that camera's extrinsics image.")


class MarkerSet(Model):
    aruco: ArucoSet | None = None
    points: list[MeasuredPoint] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check(self) -> MarkerSet:
        if self.aruco is None and not self.points:
            raise ValueError("give aruco markers, measured points or both")
        if self.aruco is not None:
            ids = [m.id for m in self.aruco.markers]
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise ValueError(f"aruco marker ids must be unique (repeated: {', '.join(map(str, dup))})")
        pids = [p.id for p in self.points]
        dup = sorted({i for i in pids if pids.count(i) > 1})
        if dup:
            raise ValueError(f"point ids must be unique (repeated: {', '.join(dup)})")
        return self

    # ------------------------------------------------------------------ lookup
    def marker(self, marker_id: int) -> ArucoMarker | None:
        if self.aruco is None:
            return None
        return next((m for m in self.aruco.markers if m.id == marker_id), None)

    def marker_corners(self, marker_id: int) -> np.ndarray:
        """(4, 3) room coordinates of a marker's corners in OpenCV's order (as printed: TL, TR, BR, BL)."""
        m = self.marker(marker_id)
        if m.corners is not None:
            return np.asarray(m.corners, dtype=np.float64)
        R, t = m.frame()
        s = (m.size or self.aruco.size) / 2
        local = np.array([[-s, s, 0], [s, s, 0], [s, -s, 0], [-s, -s, 0]])
        return local @ R.T + t

    def marker_centre(self, marker_id: int) -> np.ndarray:
        return self.marker_corners(marker_id).mean(axis=0)

    def point(self, point_id: str) -> MeasuredPoint | None:
        return next((p for p in self.points if p.id == point_id), None)

    def with_marker_moved(self, marker_id: int, offset: XYZ) -> MarkerSet:
        """A copy in which one marker's measured position is off by ``offset`` (a tape-measure mistake)."""
        doc = self.model_dump()
        for m in doc["aruco"]["markers"]:
            if m["id"] == marker_id:
                if m["center"] is not None:
                    m["center"] = tuple(np.add(m["center"], offset).tolist())
                else:
                    m["corners"] = [tuple(np.add(c, offset).tolist()) for c in m["corners"]]
        return MarkerSet.model_validate(doc)


def markers_from_dict(data, source: str) -> MarkerSet:
    if not isinstance(data, dict):
        raise CalibrateError(f"{source}: expected a mapping with aruco and/or points, got {type(data).__name__}", 2)
    try:
        ms = MarkerSet.model_validate(data)
    except ValidationError as exc:
        raise CalibrateError(f"{source}: invalid markers file:\n" + "\n".join(f"  {e}" for e in format_errors(exc)), 2) from None
    if ms.aruco is not None:
        try:
            n = dictionary_size(ms.aruco.dictionary)
        except CalibrateError as exc:
            raise CalibrateError(f"{source}: invalid markers file:\n  aruco.dictionary: {exc}", 2) from None
        bad = [f"  aruco.markers[{i}].id: {m.id} is not in {ms.aruco.dictionary} (ids 0-{n - 1})"
               for i, m in enumerate(ms.aruco.markers) if m.id >= n]
        if bad:
            raise CalibrateError(f"{source}: invalid markers file:\n" + "\n".join(bad), 2)
    return ms


def load_markers(path: str | Path) -> MarkerSet:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise CalibrateError(f"{path}: markers file not found", 2) from None
    except OSError as exc:
        raise CalibrateError(f"{path}: cannot read: {exc.strerror}", 2) from None
    except yaml.YAMLError as exc:
        raise CalibrateError(f"{path}: {yaml_problem(exc)}", 2) from None
    return markers_from_dict(data, str(path))


def yaml_problem(exc: yaml.YAMLError) -> str:
    """``YAML syntax error at line L, column C: what`` for a parse error."""
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "?"
    return f"YAML syntax error at {where}: {getattr(exc, 'problem', exc)}"


def detect_markers(image: np.ndarray, dictionary: str) -> tuple[dict[int, np.ndarray], list[int]]:
    """ArUco markers in an image: ({id: (4, 2) corners, sub-pixel}, ids seen more than once (dropped))."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(aruco_dictionary(dictionary), params)
    corners, ids, _ = detector.detectMarkers(to_gray(image))
    if ids is None:
        return {}, []
    ids = [int(i) for i in np.asarray(ids).ravel()]
    twice = sorted({i for i in ids if ids.count(i) > 1})
    found = {i: np.asarray(c, np.float64).reshape(4, 2) for i, c in zip(ids, corners) if i not in twice}
    return found, twice
