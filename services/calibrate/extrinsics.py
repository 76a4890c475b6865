"""Camera poses in the room frame from markers and measured points, and their cross-checks.

An *item* is one ArUco marker (its 4 corners) or one tape-measured point.  A camera's pose is
``cv2.solvePnP`` (SQPnP, refined by Levenberg-Marquardt) on the items it sees, with the room
coordinates from the markers file: every camera calibrated against the same markers file is in
the same room frame, and markers seen by several cameras tie them together.

Each item is checked *leave one out*: the poses of the cameras that see it are solved without
it, and where they see it is compared with where the markers file says it is (triangulated
from two or more cameras; from one camera, the ray meets the horizontal plane at the item's
height).  An item more than ``max_item_m`` (5 cm) off is a measurement mistake (or a marker
that was moved): the worst one is set aside and the check repeated, as long as every camera
keeps two items and three remain.  ``assess`` does this for one camera (``eldercare calibrate
extrinsics``) or for all cameras of a room (``eldercare calibrate report``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..common.camera import Camera
from . import CalibrateError
from .markers import MarkerSet, detect_markers

MAX_ITEM_M = 0.05
MIN_ITEMS = 2  # items a pose needs (and at least 4 points)


def marker_key(marker_id: int) -> str:
    return f"marker {marker_id}"


def point_key(point_id: str) -> str:
    return f"point {point_id}"


@dataclass
class Observation:
    """What one camera's extrinsics image showed: marker corners and measured points, in pixels."""

    camera: str
    image_size: tuple[int, int]
    markers: dict[int, np.ndarray] = field(default_factory=dict)  # id -> (4, 2)
    points: dict[str, np.ndarray] = field(default_factory=dict)  # id -> (2,)

    def items(self, markers: MarkerSet) -> list[str]:
        """The items seen here that the markers file knows."""
        return ([marker_key(i) for i in sorted(self.markers) if markers.marker(i) is not None]
                + [point_key(p) for p in sorted(self.points) if markers.point(p) is not None])

    def pixels(self, key: str) -> np.ndarray:
        kind, ident = key.split(" ", 1)
        return self.markers[int(ident)] if kind == "marker" else self.points[ident].reshape(1, 2)

    def scaled(self, width: int, height: int) -> Observation:
        sx, sy = width / self.image_size[0], height / self.image_size[1]

        def f(p):
            return (np.asarray(p) + 0.5) * [sx, sy] - 0.5

        return Observation(self.camera, (width, height), {k: f(v) for k, v in self.markers.items()},
                           {k: f(v) for k, v in self.points.items()})

    def to_json(self) -> dict:
        return {"camera": self.camera, "image_size": list(self.image_size),
                "markers": {str(k): np.round(v, 3).tolist() for k, v in self.markers.items()},
                "points": {k: np.round(v, 3).tolist() for k, v in self.points.items()}}

    @classmethod
    def from_json(cls, d: dict) -> Observation:
        return cls(d["camera"], tuple(d["image_size"]),
                   {int(k): np.asarray(v, np.float64).reshape(4, 2) for k, v in d.get("markers", {}).items()},
                   {k: np.asarray(v, np.float64).reshape(2) for k, v in d.get("points", {}).items()})


def observe(image: np.ndarray, camera: str, markers: MarkerSet) -> tuple[Observation, list[int], list[int]]:
    """What one camera's image shows of the markers file: (observation, ids seen but not in the
    file, ids seen more than once).  Measured points come from their ``pixels`` for this camera;
    one outside the image raises CalibrateError (exit 2)."""
    h, w = image.shape[:2]
    obs = Observation(camera, (w, h))
    unknown: list[int] = []
    twice: list[int] = []
    if markers.aruco is not None:
        found, twice = detect_markers(image, markers.aruco.dictionary)
        unknown = sorted(i for i in found if markers.marker(i) is None)
        obs.markers = {i: c for i, c in found.items() if markers.marker(i) is not None}
    for p in markers.points:
        if camera in p.pixels:
            u, v = p.pixels[camera]
            if not (0 <= u < w and 0 <= v < h):
                raise CalibrateError(f"point {p.id}: pixel ({u:g}, {v:g}) for {camera} is outside the {w}x{h} image", 2)
            obs.points[p.id] = np.array([u, v], np.float64)
    return obs, unknown, twice


def world_points(markers: MarkerSet, key: str) -> np.ndarray:
    kind, ident = key.split(" ", 1)
    return markers.marker_corners(int(ident)) if kind == "marker" else np.asarray(markers.point(ident).at, np.float64).reshape(1, 3)


def world_centre(markers: MarkerSet, key: str) -> np.ndarray:
    return world_points(markers, key).mean(axis=0)


def _flat(markers: MarkerSet, key: str) -> bool:
    """A marker given by centre and yaw lies flat: its height is known better than its ray depth."""
    kind, ident = key.split(" ", 1)
    return kind == "point" or markers.marker(int(ident)).corners is None


# ------------------------------------------------------------------------------ poses
def correspondences(obs: Observation, markers: MarkerSet, exclude=()) -> tuple[np.ndarray, np.ndarray, list[str]]:
    keys = [k for k in obs.items(markers) if k not in exclude]
    if not keys:
        return np.zeros((0, 3)), np.zeros((0, 2)), []
    obj = np.concatenate([world_points(markers, k) for k in keys])
    img = np.concatenate([obs.pixels(k) for k in keys])
    return obj, img, keys


def solve_pose(intrinsics: Camera, obs: Observation, markers: MarkerSet, exclude=()) -> Camera | None:
    """The camera placed in the room from the items it sees (without ``exclude``); None with too few."""
    obj, img, keys = correspondences(obs, markers, exclude)
    if len(keys) < MIN_ITEMS or len(obj) < 4:
        return None
    K, dist = intrinsics.K, intrinsics.dist
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        return None
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    cam = Camera(K, dist, rvec.ravel(), tvec.ravel(), intrinsics.width, intrinsics.height)
    if not cam.project(obj).in_front.all():
        return None
    return cam


def reprojection_px(cam: Camera, obs: Observation, markers: MarkerSet, keys: list[str]) -> dict[str, float]:
    """RMS reprojection error (pixels) of each item with this pose."""
    out = {}
    for k in keys:
        uv = cam.project(world_points(markers, k)).uv
        out[k] = float(np.sqrt(np.mean(np.sum((uv - obs.pixels(k)) ** 2, axis=1))))
    return out


def rms(values) -> float:
    v = np.asarray(list(values), np.float64)
    return float(np.sqrt(np.mean(v ** 2))) if v.size else float("nan")


def item_ray(cam: Camera, obs: Observation, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction) of the ray through the item's centre: a marker's centre is where
    its diagonals cross (in undistorted coordinates, so exact for a flat marker)."""
    px = obs.pixels(key)
    if len(px) == 1:
        o, d = cam.rays(px)
        return o, d[0]
    n = cv2.undistortPoints(px.reshape(-1, 1, 2), cam.K, cam.dist).reshape(4, 2)
    h = np.column_stack([n, np.ones(4)])
    centre = np.cross(np.cross(h[0], h[2]), np.cross(h[1], h[3]))
    d = cam.R.T @ np.array([centre[0] / centre[2], centre[1] / centre[2], 1.0])
    return cam.center, d / np.linalg.norm(d)


def triangulate(rays: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray | None:
    """The point nearest (least squares) to two or more rays, None when they are nearly parallel."""
    A, b = np.zeros((3, 3)), np.zeros(3)
    for o, d in rays:
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ o
    if np.linalg.cond(A) > 1e4:
        return None
    return np.linalg.solve(A, b)


def ray_distance(ray: tuple[np.ndarray, np.ndarray], p: np.ndarray) -> float:
    o, d = ray
    v = p - o
    return float(np.linalg.norm(v - (v @ d) * d))


@dataclass
class ItemCheck:
    key: str
    cameras: list[str]
    seen_at: list[float] | None  # where the cameras see it (room coordinates), None if not solvable
    offset_m: float | None  # distance between seen_at and the measured position
    spread_m: float | None = None  # RMS distance of the cameras' rays to seen_at (2+ cameras)

    def to_json(self) -> dict:
        r = (lambda x: None if x is None else round(float(x) * 100, 2))
        return {"item": self.key, "cameras": self.cameras, "seen_at": None if self.seen_at is None else np.round(self.seen_at, 4).tolist(),
                "offset_cm": r(self.offset_m), "spread_cm": r(self.spread_m)}


def locate(poses: dict[str, Camera], observations: dict[str, Observation], markers: MarkerSet, key: str) -> ItemCheck:
    """Where the cameras in ``poses`` see the item, compared with its measured position."""
    measured = world_centre(markers, key)
    rays = {c: item_ray(cam, observations[c], key) for c, cam in poses.items()}
    seen = triangulate(list(rays.values())) if len(rays) >= 2 else None
    spread = None
    if seen is not None:
        spread = rms(ray_distance(r, seen) for r in rays.values())
    elif rays:
        o, d = next(iter(rays.values()))
        if _flat(markers, key) and abs(d[2]) > 0.15:  # meet the horizontal plane at the measured height
            s = (measured[2] - o[2]) / d[2]
            seen = o + s * d if s > 0 else None
        if seen is None:  # the point of the ray nearest the measured position
            seen = o + max(0.0, (measured - o) @ d) * d
    if seen is None:
        return ItemCheck(key, sorted(rays), None, None)
    return ItemCheck(key, sorted(rays), seen.tolist(), float(np.linalg.norm(seen - measured)), spread)


@dataclass
class Assessment:
    poses: dict[str, Camera | None]  # each camera placed without the flagged items
    checks: dict[str, ItemCheck]  # leave-one-out check of every item
    flagged: list[str]  # items set aside as wrongly measured, worst first
    reprojection: dict[str, dict[str, float]]  # camera -> item -> RMS px (items used)


def assess(observations: dict[str, Observation], intrinsics: dict[str, Camera], markers: MarkerSet,
           max_item_m: float = MAX_ITEM_M) -> Assessment:
    """Place the cameras, setting aside wrongly measured items, and check every item leave-one-out.

    Which items to set aside is chosen among: none, any one, any two (with six items or more),
    keeping three items and every camera's pose: the choice with the least truncated squared
    offset (MSAC: an item counts min(offset, max_item_m)^2), plus a quarter of that cap per item
    set aside, wins.  A set-aside item whose own check is then within the limit is taken back."""
    cams = list(observations)
    seen_by: dict[str, list[str]] = {}
    for c in cams:
        for k in observations[c].items(markers):
            seen_by.setdefault(k, []).append(c)
    keys = list(seen_by)
    cap = max_item_m ** 2

    def poses_without(excl) -> dict[str, Camera]:
        out = {}
        for c in cams:
            p = solve_pose(intrinsics[c], observations[c], markers, excl)
            if p is not None:
                out[c] = p
        return out

    def check(poses: dict[str, Camera], k: str) -> ItemCheck:
        return locate({c: p for c, p in poses.items() if c in seen_by[k]}, observations, markers, k)

    placed = set(poses_without(()))

    def cost(excl: tuple[str, ...]) -> float:
        poses = poses_without(excl)
        if set(poses) != placed:
            return np.inf
        total = 0.0
        for k in keys:
            off = check(poses, k).offset_m
            total += cap if off is None else min(off * off, cap)
        return total + 0.25 * cap * len(excl)

    hypotheses: list[tuple[str, ...]] = [()]
    if len(keys) >= 4:
        hypotheses += [(k,) for k in keys]
    if len(keys) >= 6:
        hypotheses += [(a, b) for i, a in enumerate(keys) for b in keys[i + 1:]]
    best = min(hypotheses, key=cost)  # min keeps the first of equals: the fewest set aside
    final = poses_without(best)
    flagged = [k for k in best if (check(final, k).offset_m or 0.0) > max_item_m]
    if len(flagged) != len(best):
        final = poses_without(tuple(flagged))
    checks = {}
    for k in keys:
        if k in flagged:
            checks[k] = check(final, k)
        else:
            checks[k] = check(poses_without(tuple(flagged) + (k,)), k)
    flagged.sort(key=lambda k: -(checks[k].offset_m or 0.0))
    reproj = {}
    for c, p in final.items():
        used = [k for k in observations[c].items(markers) if k not in flagged]
        reproj[c] = reprojection_px(p, observations[c], markers, used)
    return Assessment({c: final.get(c) for c in cams}, checks, flagged, reproj)
