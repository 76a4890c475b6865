"""Baseline: 2D blobs first, then 3D (the approach the paper argues against, section III).

Per camera, the motion mask's connected components (``cv2.connectedComponentsWithStats``) of
at least ``min_area_px`` pixels are the people seen; their centroids are triangulated across
every pair of cameras with ``cv2.triangulatePoints``.  A pair of blobs is a candidate person
when the point reprojects close to both centroids, lies in the room, and lands inside a blob
in (almost) every other camera that sees it (that check removes most "ghosts", where the
rays of two different people cross).  Candidates within ``cluster_radius_m`` of each other are
one person, at their average.  Over time, detections are associated with tracks by nearest
neighbour (x-y, within ``gate_m``); a track unseen for ``max_missing_s`` ends.

Height: the triangulated centroid of two silhouettes is the middle of the body, which is not
the point our tracker publishes (the torso centre, see docs/TRACKER.md).  With ``z_model =
"torso"`` (default) the top of the person is measured instead, where the ray through the top of
each blob passes over the person's x-y, and the torso is placed below it by the tracker's own
rule (``TrackerParams.body.head_to_torso_m``, ``torso_fraction``), so 3D errors compare like with
like; ``"centroid"`` publishes the triangulated point.

Input: one :class:`~services.common.schema.MaskFrame` per camera per step (None: no frame), as
for ``services.tracker``; output: track dicts in ``Track.to_dict()`` form (``Track.from_dict``
gives the objects the alarm engine reads).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from services.common.camera import Camera
from services.common.config import TrackerParams
from services.common.schema import MaskFrame, Track


@dataclass
class Blob:
    camera: int
    centroid: np.ndarray  # (2,) pixels of the real (distorted) image
    box: tuple[int, int, int, int]  # x0, y0, x1, y1 (exclusive)
    area: int

    @property
    def height(self) -> int:
        return self.box[3] - self.box[1]


@dataclass
class Detection:
    position: np.ndarray  # (3,) the average of the candidates: centroid height
    cameras: list[int]  # cameras whose blobs support it
    support: float  # share of the cameras that see the point and put it inside a blob
    top: float | None = None  # measured height of the top of the person


@dataclass
class _TrackState:
    id: int
    position: np.ndarray
    born: float
    last_t: float
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hits: int = 1
    support: float = 0.0
    cameras: list[str] = field(default_factory=list)


class BlobTriangulator:
    def __init__(self, cameras: dict[str, Camera], lo: tuple[float, float, float], hi: tuple[float, float, float],
                 min_area_px: int = 100, reproj_px: float = 6.0, reproj_fraction: float = 0.15, margin_m: float = 0.3,
                 max_height_m: float = 2.1, cluster_radius_m: float = 0.5, gate_m: float = 0.7, max_missing_s: float = 1.0,
                 min_hits: int = 3, z_model: Literal["torso", "centroid"] = "torso", params: TrackerParams | None = None):
        if len(cameras) < 2:
            raise ValueError(f"the triangulation baseline needs at least two cameras, got {len(cameras)} ({', '.join(cameras)})")
        if z_model not in ("torso", "centroid"):
            raise ValueError(f"z_model must be 'torso' or 'centroid', got {z_model!r}")
        self.ids = list(cameras)
        self.cams = [cameras[i] for i in self.ids]
        self.P = [c.K @ np.column_stack([c.R, c.tvec]) for c in self.cams]  # ideal (undistorted) projections
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.min_area = int(min_area_px)
        self.reproj_px = reproj_px
        self.reproj_fraction = reproj_fraction
        self.margin = margin_m
        self.max_height = max_height_m
        self.cluster_radius = cluster_radius_m
        self.gate = gate_m
        self.max_missing = max_missing_s
        self.min_hits = min_hits
        self.z_model = z_model
        p = params or TrackerParams()
        self.head_to_torso, self.torso_fraction = p.body.head_to_torso_m, p.body.torso_fraction
        self.tracks_state: list[_TrackState] = []
        self.lost: list[dict] = []  # tracks that ended in the last step (last state)
        self._next_id = 1

    # ---------------------------------------------------------------- 2D
    def blobs(self, c: int, mask: np.ndarray) -> list[Blob]:
        """The connected components of a motion mask that are big enough to be a person."""
        cam = self.cams[c]
        if mask.shape != (cam.height, cam.width):
            raise ValueError(f"camera {self.ids[c]}: mask is {mask.shape[1]}x{mask.shape[0]}, calibration is {cam.width}x{cam.height}")
        n, _, stats, cents = cv2.connectedComponentsWithStats(np.ascontiguousarray(mask, dtype=np.uint8), connectivity=8)
        out = []
        for k in range(1, n):
            x, y, w, h, area = (int(v) for v in stats[k])
            if area >= self.min_area:
                out.append(Blob(c, cents[k].astype(float), (x, y, x + w, y + h), area))
        return out

    def _ideal(self, c: int, uv: np.ndarray) -> np.ndarray:
        """Real-image pixels -> pixels of the ideal pinhole with the same K (distortion removed)."""
        cam = self.cams[c]
        if not (cam.dist.size and np.any(cam.dist)):
            return uv
        return cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist, P=cam.K).reshape(-1, 2)

    # ---------------------------------------------------------------- 3D
    def detect(self, frames: dict[str, MaskFrame | None]) -> list[Detection]:
        """The people of one instant: pairwise-triangulated blob centroids, checked and clustered."""
        unknown = set(frames) - set(self.ids)
        if unknown:
            raise KeyError(f"masks from unknown camera(s) {', '.join(sorted(unknown))} (cameras: {', '.join(self.ids)})")
        masks: list[np.ndarray | None] = []
        for cid in self.ids:
            f = frames.get(cid)
            # a camera learning its background, or just re-learning it after a lighting change, has an empty mask that means nothing
            masks.append(None if f is None or f.settling or f.lighting_change else f.motion)
        blobs = [self.blobs(c, m) if m is not None else [] for c, m in enumerate(masks)]
        ideal = [self._ideal(c, np.array([b.centroid for b in bs])) if bs else np.zeros((0, 2)) for c, bs in enumerate(blobs)]
        cand_x, cand_err = [], []
        for a in range(len(self.cams)):
            for b in range(a + 1, len(self.cams)):
                if not len(ideal[a]) or not len(ideal[b]):
                    continue
                ia, ib = np.meshgrid(np.arange(len(ideal[a])), np.arange(len(ideal[b])), indexing="ij")
                ia, ib = ia.ravel(), ib.ravel()
                X = cv2.triangulatePoints(self.P[a], self.P[b], ideal[a][ia].T.astype(np.float64), ideal[b][ib].T.astype(np.float64))
                w = X[3]
                ok = np.abs(w) > 1e-9
                X = (X[:3] / np.where(ok, w, 1.0)).T
                err_a = self._reproj(a, X, ideal[a][ia])
                err_b = self._reproj(b, X, ideal[b][ib])
                tol_a = np.maximum(self.reproj_px, self.reproj_fraction * np.array([blobs[a][i].height for i in ia]))
                tol_b = np.maximum(self.reproj_px, self.reproj_fraction * np.array([blobs[b][i].height for i in ib]))
                ok &= (err_a <= tol_a) & (err_b <= tol_b) & self._in_room(X)
                cand_x.append(X[ok])
                cand_err.append((err_a / tol_a + err_b / tol_b)[ok])
        if not cand_x or not sum(len(x) for x in cand_x):
            return []
        X = np.concatenate(cand_x)
        err = np.concatenate(cand_err)
        support, seen, cams = self._support(X, blobs, masks)
        keep = (seen > 0) & (seen - support <= np.where(seen >= 3, 1, 0))
        X, err, support, seen, cams = X[keep], err[keep], support[keep], seen[keep], cams[keep]
        out: list[Detection] = []
        order = np.lexsort((err, -support))  # most supported first, then best reprojection
        free = np.ones(len(X), bool)
        for i in order:
            if not free[i]:
                continue
            d = np.linalg.norm(X[:, :2] - X[i, :2], axis=1)
            members = free & (d < self.cluster_radius)
            free &= ~members
            pos = X[members].mean(axis=0)
            used = [c for c in range(len(self.cams)) if cams[members, c].any()]
            det = Detection(pos, used, float(support[i] / seen[i]))
            det.top = self._top(pos, blobs)
            out.append(det)
        return out

    def _reproj(self, c: int, X: np.ndarray, uv: np.ndarray) -> np.ndarray:
        q = self.P[c] @ np.column_stack([X, np.ones(len(X))]).T
        z = np.where(q[2] > 1e-6, q[2], np.nan)
        err = np.hypot(q[0] / z - uv[:, 0], q[1] / z - uv[:, 1])
        return np.where(np.isfinite(err), err, np.inf)

    def _in_room(self, X: np.ndarray) -> np.ndarray:
        lo = self.lo - [self.margin, self.margin, 0.0]
        hi = np.array([self.hi[0] + self.margin, self.hi[1] + self.margin, min(self.hi[2], self.max_height)])
        return np.isfinite(X).all(axis=1) & (X >= lo).all(axis=1) & (X <= hi).all(axis=1)

    def _support(self, X: np.ndarray, blobs: list[list[Blob]], masks: list[np.ndarray | None]):
        """Per point: cameras that see it inside a blob's box, cameras that see it at all (with a mask), and which."""
        C = len(self.cams)
        inside = np.zeros((len(X), C), bool)
        sees = np.zeros((len(X), C), bool)
        for c, cam in enumerate(self.cams):
            if masks[c] is None:
                continue
            p = cam.project(X)
            sees[:, c] = p.in_image
            for b in blobs[c]:
                x0, y0, x1, y1 = b.box
                mx, my = 0.1 * (x1 - x0), 0.1 * (y1 - y0)
                inside[:, c] |= p.in_image & (p.uv[:, 0] >= x0 - mx) & (p.uv[:, 0] < x1 + mx) & (p.uv[:, 1] >= y0 - my) & (p.uv[:, 1] < y1 + my)
        return inside.sum(axis=1), sees.sum(axis=1), inside

    def _top(self, pos: np.ndarray, blobs: list[list[Blob]]) -> float | None:
        """Height of the person's top: median over cameras of where the ray through the top of
        the blob that holds the person passes over the person's x-y."""
        tops = []
        for c, cam in enumerate(self.cams):
            p = cam.project(pos[None])
            if not p.in_image[0]:
                continue
            u, v = p.uv[0]
            holding = [b for b in blobs[c] if b.box[0] <= u < b.box[2] and b.box[1] <= v < b.box[3]]
            if not holding:
                continue
            b = min(holding, key=lambda b: np.hypot(*(b.centroid - (u, v))))
            o, d = cam.rays(np.array([[b.centroid[0], b.box[1]]], float))
            d = d[0]
            dxy = d[:2] @ d[:2]
            if dxy < 1e-9:
                continue
            s = max(0.0, float((pos[:2] - o[:2]) @ d[:2] / dxy))
            tops.append(float(o[2] + s * d[2]))
        if not tops:
            return None
        return float(np.clip(np.median(tops), 0.0, self.max_height))

    def _height(self, det: Detection) -> float:
        if self.z_model == "centroid" or det.top is None:
            return float(det.position[2])
        return max(det.top - self.head_to_torso, self.torso_fraction * det.top)

    # ------------------------------------------------------------ tracking
    def step(self, t: float, frames: dict[str, MaskFrame | None]) -> list[dict]:
        """Masks of one instant in, the published tracks out (``Track.to_dict()`` dicts)."""
        dets = self.detect(frames)
        points = [np.array([d.position[0], d.position[1], self._height(d)]) for d in dets]
        pairs = sorted(
            (float(np.linalg.norm(tr.position[:2] - p[:2])), k, j)
            for k, tr in enumerate(self.tracks_state) for j, p in enumerate(points)
        )
        used_t, used_d = set(), set()
        for dist, k, j in pairs:
            if dist >= self.gate or k in used_t or j in used_d:
                continue
            used_t.add(k)
            used_d.add(j)
            tr = self.tracks_state[k]
            if t > tr.last_t:
                a = min(1.0, (t - tr.last_t) / 0.5)
                tr.velocity = (1 - a) * tr.velocity + a * (points[j] - tr.position) / (t - tr.last_t)
            tr.position, tr.last_t, tr.hits = points[j], t, tr.hits + 1
            tr.support, tr.cameras = dets[j].support, [self.ids[c] for c in dets[j].cameras]
        for j, p in enumerate(points):
            if j not in used_d:
                self.tracks_state.append(_TrackState(self._next_id, p, t, t, support=dets[j].support,
                                                     cameras=[self.ids[c] for c in dets[j].cameras]))
                self._next_id += 1
        alive = [tr for tr in self.tracks_state if t - tr.last_t <= self.max_missing]
        self.lost = [self._dict(tr, t) for tr in self.tracks_state if tr not in alive and tr.hits >= self.min_hits]
        self.tracks_state = alive
        return [self._dict(tr, t) for tr in alive if tr.hits >= self.min_hits]

    @staticmethod
    def _dict(tr: _TrackState, t: float) -> dict:
        x, y, z = tr.position
        vx, vy, vz = tr.velocity
        return Track(tr.id, float(x), float(y), float(z), float(vx), float(vy), float(vz), tr.support,
                     age_s=float(t - tr.born), cameras=list(tr.cameras)).to_dict()


def for_room(cameras: dict[str, Camera], bounds, **kw) -> BlobTriangulator:
    """A triangulator for a room's cameras and bounds (``Room.bounds`` or ``Scenario.bounds``)."""
    return BlobTriangulator(cameras, tuple(bounds.min), tuple(bounds.max), **kw)
