"""The simulation: a scenario's people moving in its room, seen by its cameras, with ground truth.

Frame i of every camera is the instant t = i / fps.  ``render`` gives what a camera sees (BGR
image, person labels, depth); ``truth`` the ground truth of a frame; ``events`` the falls,
entries and exits.  Everything is a pure function of (scenario, seed, camera, frame): the
sensor noise of camera c at frame i comes from ``np.random.default_rng([seed, c, i])``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from services.common.camera import Camera

from .body import TORSO_PARTS, WEARS, body_points, sample_points, skeleton
from .motion import Timeline
from .raster import FrameBuffers, draw_capsules
from .room import CameraRays, StaticScene, render_static
from .scenario import Scenario, SimCamera, load_scenario

ON_FLOOR_TORSO_M = 0.5  # a person down on the floor (fallen, or getting up) has the torso centre below this


@dataclass
class Render:
    image: np.ndarray  # (H, W, 3) uint8 BGR; grey and ir cameras give three equal channels
    labels: np.ndarray  # (H, W) int16: 0 background, k = person index + 1 where that person is the visible surface
    depth: np.ndarray  # (H, W) float32 camera z in metres (inf where a failed camera sees nothing)
    failed: bool = False


@dataclass
class PersonTruth:
    id: str
    torso: np.ndarray  # (3,) middle of the chest/belly segment
    centroid: np.ndarray  # (3,) volume-weighted body centroid
    head: np.ndarray  # (3,) head centre
    posture: str
    on_floor: bool
    in_room: bool
    visible: dict[str, float] = field(default_factory=dict)  # camera id -> fraction of the body visible

    def to_dict(self) -> dict:
        r = lambda v: [round(float(x), 4) for x in v]  # noqa: E731
        return {"id": self.id, "torso": r(self.torso), "centroid": r(self.centroid), "head": r(self.head), "posture": self.posture,
                "on_floor": self.on_floor, "in_room": self.in_room, "visible": {k: round(v, 4) for k, v in self.visible.items()}}


@dataclass
class FrameTruth:
    t: float
    frame: int
    people: list[PersonTruth]
    failed: list[str] = field(default_factory=list)  # cameras delivering no frame at t

    def to_dict(self) -> dict:
        return {"frame": self.frame, "t": round(self.t, 6), "people": [p.to_dict() for p in self.people], "failed_cameras": self.failed}


@dataclass(frozen=True)
class Event:
    t: float
    kind: str  # entered, left, fall_start, reached_floor, got_up
    person: str

    def to_dict(self) -> dict:
        return {"t": round(self.t, 6), "kind": self.kind, "person": self.person}


@dataclass(frozen=True)
class PersonFrame:
    """One person posed at one instant: capsules and truth points."""

    a: np.ndarray
    b: np.ndarray
    posture: str
    present: bool
    in_room: bool
    on_floor: bool
    torso: np.ndarray
    centroid: np.ndarray
    head: np.ndarray


class _CameraView:
    """Everything fixed about one camera: its model, rays, the pre-rendered room and a noise bank."""

    NOISE_BANK_FRAMES = 2

    def __init__(self, index: int, spec: SimCamera, cam: Camera, scenario: Scenario, seed: int):
        self.index, self.spec, self.cam = index, spec, cam
        self.rays = CameraRays.of(cam)
        self.static: StaticScene = render_static(cam, self.rays, scenario.room, scenario.lighting)
        h, w = cam.height, cam.width
        yy, xx = np.mgrid[0:h, 0:w]
        r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
        self.vignette = (1.0 - 0.18 * r2).astype(np.float32)[..., None]
        channels = 3 if spec.colour else 1
        self.pixels = h * w * channels
        bank_rng = np.random.default_rng([seed, index, 0x5EED])
        self.noise = (bank_rng.standard_normal(self.NOISE_BANK_FRAMES * self.pixels, dtype=np.float32) * spec.noise)


class Simulation:
    """A scenario made concrete: people's poses, camera images and ground truth at every frame."""

    def __init__(self, scenario: Scenario | str | Path, seed: int = 0):
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.seed = int(seed)
        self.fps = float(self.scenario.fps)
        self.people = self.scenario.people
        self.timelines: list[Timeline] = self.scenario._timelines
        self._albedo = [np.array([getattr(p, part) for part in WEARS], dtype=np.float64)[:, ::-1] / 255.0 for p in self.people]  # BGR
        self._views: dict[str, _CameraView] = {}
        light = self.scenario.lighting
        to_light = -np.asarray(light.direction, dtype=np.float64)
        self._to_light = to_light / np.linalg.norm(to_light)
        self._switches = sorted(light.switches, key=lambda s: s.at)
        self._pose_cache = lru_cache(maxsize=8)(self._pose_frame)
        self._render_cache = lru_cache(maxsize=16)(self._geometry)

    # ----------------------------------------------------------------- cameras
    @property
    def camera_ids(self) -> list[str]:
        return self.scenario.camera_ids

    def frame_count(self, camera_id: str | None = None) -> int:
        if camera_id is not None:
            self.scenario.sim_camera(camera_id)
        return int(round(self.scenario.duration_s * self.fps))

    def camera(self, camera_id: str) -> Camera:
        return self._view(camera_id).cam

    def sim_camera(self, camera_id: str) -> SimCamera:
        return self.scenario.sim_camera(camera_id)

    def camera_failed(self, camera_id: str, t: float) -> bool:
        return any(w.start <= t < w.end for w in self.scenario.sim_camera(camera_id).failures)

    def _view(self, camera_id: str) -> _CameraView:
        view = self._views.get(camera_id)
        if view is None:
            spec = self.scenario.sim_camera(camera_id)
            view = _CameraView(self.camera_ids.index(camera_id), spec, self._make_camera(spec), self.scenario, self.seed)
            self._views[camera_id] = view
        return view

    def _make_camera(self, spec: SimCamera) -> Camera:
        w, h = spec.resolution
        if spec.calibration is None:
            return Camera.look_at(spec.position, spec.look_at, w, h, hfov_deg=spec.hfov)
        cam = spec.calibration.camera(self.scenario._base_dir)
        cam = cam.scaled(w, h) if (cam.width, cam.height) != (w, h) else cam
        X, Y, Z = self.scenario.room.size
        if not all(0 < c < s for c, s in zip(cam.center, (X, Y, Z))):
            raise ValueError(f"camera {spec.id!r}: its calibration puts it at {np.round(cam.center, 2).tolist()}, outside the room")
        return cam

    # ------------------------------------------------------------------- time
    def time(self, frame_index: int) -> float:
        return frame_index / self.fps

    def light_level(self, t: float) -> float:
        """Room light level at time t: the ambient level, lights switched on/off, slow drift."""
        light = self.scenario.lighting
        level = light.ambient
        for s in self._switches:
            if t < s.at:
                break
            ramp = 1.0 if s.ramp_s <= 0 else min(1.0, (t - s.at) / s.ramp_s)
            level = level + (s.level - level) * ramp
        return level * (1.0 + light.drift * np.sin(2 * np.pi * t / light.drift_period_s))

    # ------------------------------------------------------------------ people
    def _pose_frame(self, frame_index: int) -> tuple[PersonFrame, ...]:
        t = self.time(frame_index)
        X, Y, _ = self.scenario.room.size
        out = []
        for tl in self.timelines:
            pose, posture, present = tl.sample(t)
            a, b = skeleton(pose, tl.dim)
            pts = body_points(a, b, tl.dim)
            in_room = bool(present and 0.0 <= pts.torso[0] <= X and 0.0 <= pts.torso[1] <= Y)
            on_floor = bool(in_room and posture in ("falling", "on_floor", "getting_up") and pts.torso[2] < ON_FLOOR_TORSO_M)
            out.append(PersonFrame(a, b, posture, present, in_room, on_floor, pts.torso, pts.centroid, pts.head))
        return tuple(out)

    def events(self) -> list[Event]:
        evs = [Event(t, kind, p.id) for p, tl in zip(self.people, self.timelines) for t, kind in tl.events if t <= self.scenario.duration_s]
        return sorted(evs, key=lambda e: (e.t, e.person, e.kind))

    # --------------------------------------------------------------- rendering
    def _geometry(self, camera_id: str, frame_index: int) -> FrameBuffers:
        view = self._view(camera_id)
        buf = FrameBuffers(view.static.radiance.copy(), view.static.depth.copy(), np.zeros(view.static.depth.shape, np.int16), {})
        for k, (pf, tl) in enumerate(zip(self._pose_cache(frame_index), self.timelines)):
            if pf.present:
                draw_capsules(buf, view.cam, view.rays, pf.a, pf.b, tl.dim.radii, self._albedo[k], k + 1, self._to_light,
                              self.scenario.lighting.diffuse)
        return buf

    def render(self, camera_id: str, frame_index: int) -> Render:
        """The frame camera_id delivers at frame_index (a black frame, no labels, while the camera has failed)."""
        view = self._view(camera_id)
        t = self.time(frame_index)
        if self.camera_failed(camera_id, t):
            h, w = view.cam.height, view.cam.width
            return Render(np.zeros((h, w, 3), np.uint8), np.zeros((h, w), np.int16), np.full((h, w), np.inf, np.float32), True)
        buf = self._render_cache(camera_id, frame_index)
        return Render(self._expose(view, buf.radiance, frame_index, t), buf.labels.copy(), buf.depth.copy())

    def _expose(self, view: _CameraView, radiance: np.ndarray, frame_index: int, t: float) -> np.ndarray:
        """Radiance -> 8-bit image: light level, vignetting, greyscale, sensor noise, JPEG."""
        spec = view.spec
        level = (self.scenario.lighting.ir_level if spec.mode == "ir" else self.light_level(t)) * spec.gain * 255.0
        if not spec.colour:
            radiance = radiance @ np.array([0.114, 0.587, 0.299], dtype=np.float32)
            radiance = radiance[..., None]
        img = radiance * (view.vignette * np.float32(level))
        if spec.noise > 0:
            offset = int(np.random.default_rng([self.seed, view.index, frame_index]).integers(0, view.noise.size - view.pixels))
            img += view.noise[offset:offset + view.pixels].reshape(img.shape)
        img = np.clip(img, 0, 255, out=img).astype(np.uint8)
        if not spec.colour:
            img = np.repeat(img, 3, axis=2)
        if spec.jpeg_quality is not None:
            ok, data = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, spec.jpeg_quality])
            img = cv2.imdecode(data, cv2.IMREAD_COLOR)
        return img

    # ------------------------------------------------------------------- truth
    def truth(self, frame_index: int) -> FrameTruth:
        t = self.time(frame_index)
        frames = self._pose_cache(frame_index)
        failed = [c for c in self.camera_ids if self.camera_failed(c, t)]
        visible: list[dict[str, float]] = [{} for _ in frames]
        for cid in self.camera_ids:
            if cid in failed:
                for v in visible:
                    v[cid] = 0.0
                continue
            buf = self._render_cache(cid, frame_index)
            cam = self._view(cid).cam
            counts = np.bincount(buf.labels.ravel(), minlength=len(frames) + 1)
            for k, pf in enumerate(frames):
                own = buf.own.get(k + 1, 0)
                if not pf.present or own == 0:
                    visible[k][cid] = 0.0
                    continue
                in_view = cam.project(sample_points(pf.a, pf.b)).in_image.mean()
                visible[k][cid] = float(counts[k + 1] / own * in_view)
        people = [PersonTruth(p.id, pf.torso, pf.centroid, pf.head, pf.posture, pf.on_floor, pf.in_room, vis)
                  for p, pf, vis in zip(self.people, frames, visible)]
        return FrameTruth(t, frame_index, people, failed)

    def body(self, person_index: int, frame_index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Capsules (a, b, radii) of a person at a frame, for tests and tools."""
        pf = self._pose_cache(frame_index)[person_index]
        return pf.a, pf.b, self.timelines[person_index].dim.radii


__all__ = ["Event", "FrameTruth", "PersonTruth", "Render", "Simulation", "TORSO_PARTS"]
