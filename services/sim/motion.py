"""Timelines: a person's list of actions compiled into time segments of poses.

``compile_person`` walks through the actions once, keeping the person's state (where they are,
which way they face, whether they stand, sit on a piece of furniture, lie on it, lie on the
floor or are outside the room) and turns each action into segments: a still pose, a blend
through key poses (sitting down, crouching, getting up), a walk with gait, or a fall (a
rotation about the feet that accelerates like a toppling body).  ``Timeline.sample(t)`` gives
the pose and posture label at any time; ``Timeline.events`` the ground-truth events.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .body import Dimensions, Pose, grounded, lerp, rotation, sample_points, skeleton
from .room import furniture_boxes

STEP_TURN_RATE = np.pi  # rad/s when turning on the spot
DOOR_OUT, DOOR_IN = 0.6, 0.7  # metres outside / inside the wall where enter starts and leave ends

POSTURES = ("absent", "standing", "walking", "sitting", "crouching", "lying", "falling", "on_floor", "getting_up")


class TimelineError(ValueError):
    def __init__(self, path: str, message: str):
        super().__init__(message)
        self.path = path


# --------------------------------------------------------------------------- key poses
def standing(xy, yaw: float, dim: Dimensions) -> Pose:
    return grounded(Pose(np.array([xy[0], xy[1], dim.hip_height]), yaw=yaw), dim)


def seated(xy, yaw: float, seat_z: float, dim: Dimensions) -> tuple[Pose, bool]:
    """Sitting with thighs level on a seat of height seat_z; True if the feet reach the floor."""
    z = seat_z + dim.radii[6]
    c = (z - dim.foot_r) / dim.shin
    shin = float(np.arccos(np.clip(c, 0.0, 1.0)))  # shin angle from vertical, forward
    k = np.pi / 2 - shin
    pose = Pose(np.array([xy[0], xy[1], z]), yaw=yaw, spine=-0.12, hip=(np.pi / 2, np.pi / 2), knee=(k, k),
                shoulder=(0.45, 0.5), elbow=(0.9, 0.8))
    return pose, bool(c <= 1.0)


def crouched(xy, yaw: float, style: str, dim: Dimensions) -> Pose:
    if style == "bend":
        p = Pose(np.array([xy[0], xy[1], 0.0]), yaw=yaw, spine=1.25, hip=(0.15, 0.15), knee=(0.3, 0.3), shoulder=(0.35, 0.2), elbow=(0.1, 0.2))
    else:
        p = Pose(np.array([xy[0], xy[1], 0.0]), yaw=yaw, spine=0.55, hip=(1.95, 1.9), knee=(2.3, 2.25), shoulder=(0.9, 0.6), elbow=(0.5, 0.4))
    return grounded(p, dim)


def lying_on(xy, yaw: float, top: float, dim: Dimensions) -> Pose:
    """On the back on a surface of height top; the head points away from yaw."""
    return Pose(np.array([xy[0], xy[1], top + dim.radii[5]]), yaw=yaw, pitch=-np.pi / 2, knee=(0.15, 0.1), shoulder=(0.25, 0.2), elbow=(0.3, 0.3))


def floor_sit(xy, yaw: float, dim: Dimensions) -> Pose:
    return Pose(np.array([xy[0], xy[1], dim.radii[5]]), yaw=yaw, spine=0.35, hip=(1.45, 1.5), knee=(0.6, 0.2), shoulder=(0.4, 0.3), elbow=(0.3, 0.3))


def kneeling(xy, yaw: float, dim: Dimensions) -> Pose:
    return Pose(np.array([xy[0], xy[1], dim.thigh + dim.radii[8]]), yaw=yaw, spine=0.3, hip=(0.1, 0.9), knee=(1.6, 1.1), shoulder=(0.6, 0.5), elbow=(0.4, 0.4))


# ---------------------------------------------------------------------------- segments
def smoothstep(s: float) -> float:
    return s * s * (3.0 - 2.0 * s)


@dataclass
class Segment:
    t0: float
    t1: float

    def frac(self, t: float) -> float:
        return 1.0 if self.t1 <= self.t0 else min(max((t - self.t0) / (self.t1 - self.t0), 0.0), 1.0)

    def sample(self, t: float) -> tuple[Pose, str]:
        raise NotImplementedError

    @property
    def end_pose(self) -> Pose:
        return self.sample(self.t1)[0]


@dataclass
class Still(Segment):
    pose: Pose
    posture: str
    present: bool = True

    def sample(self, t):
        return self.pose, self.posture


@dataclass
class Blend(Segment):
    """Through key poses with smooth starts and stops; ``ground[i]`` keeps the feet on the floor in interval i."""

    keys: list[Pose]
    labels: list[str]
    ground: list[bool]
    dim: Dimensions

    def sample(self, t):
        n = len(self.keys) - 1
        s = self.frac(t) * n
        i = min(int(s), n - 1)
        local = smoothstep(s - i)
        pose = lerp(self.keys[i], self.keys[i + 1], local)
        if self.ground[i]:
            pose = grounded(pose, self.dim)
        return pose, self.labels[i] if local < 0.5 else self.labels[i + 1]


@dataclass
class Walk(Segment):
    start: np.ndarray
    end: np.ndarray
    yaw: float
    stride: float  # metres per gait cycle
    phase0: float
    dim: Dimensions

    def phase(self, t: float) -> float:
        dist = np.linalg.norm(self.end - self.start) * self.frac(t)
        return self.phase0 + 2 * np.pi * dist / self.stride

    def sample(self, t):
        s = self.frac(t)
        xy = self.start + (self.end - self.start) * s
        ramp = min(1.0, (t - self.t0) / 0.4, (self.t1 - t) / 0.4) if self.t1 > self.t0 else 0.0
        amp = smoothstep(max(ramp, 0.0))
        ph = self.phase(t)
        left, right = np.sin(ph), np.sin(ph + np.pi)
        hip = (0.42 * amp * left, 0.42 * amp * right)
        knee = (amp * 0.9 * max(0.0, np.cos(ph)) + 0.05, amp * 0.9 * max(0.0, np.cos(ph + np.pi)) + 0.05)
        shoulder = (-0.35 * amp * left, -0.35 * amp * right)
        pose = Pose(np.array([xy[0], xy[1], self.dim.hip_height]), yaw=self.yaw, spine=0.05 * amp, hip=hip, knee=knee,
                    shoulder=shoulder, elbow=(0.25, 0.25))
        return grounded(pose, self.dim), "walking"


FALLEN_JOINTS = {  # (hip, knee, shoulder, elbow) at the end of a fall, kept on the floor plane
    "forward": ((0.0, 0.05), (0.15, 0.35), (3.0, 2.7), (0.3, 0.5)),
    "backward": ((0.05, 0.0), (0.0, 0.0), (0.25, 0.1), (0.4, 0.2)),
    "side": ((0.5, 0.1), (0.9, 0.2), (1.3, 0.4), (0.6, 0.3)),
}


@dataclass
class FallSeg(Segment):
    """Toppling about the feet: the tilt grows as s^2 (gravity), the joints go limp."""

    start_pose: Pose
    direction: str
    dim: Dimensions

    def sample(self, t):
        s = self.frac(t)
        theta = 0.5 * np.pi * s * s
        pitch = {"forward": theta, "backward": -theta}.get(self.direction, 0.0)
        roll = {"right": theta, "left": -theta}.get(self.direction, 0.0)
        key = "side" if self.direction in ("left", "right") else self.direction
        hip, knee, sh, el = FALLEN_JOINTS[key]
        p0 = self.start_pose
        target = Pose(p0.root, p0.yaw, hip=hip, knee=knee, shoulder=sh, elbow=el)
        limp = lerp(p0, target, smoothstep(s))
        R = rotation(p0.yaw, pitch, roll)
        pivot = np.array([p0.root[0], p0.root[1], 0.0])
        lift = max(self.dim.radii[5], self.dim.radii[3]) * np.sin(theta)
        root = pivot + R @ np.array([0.0, 0.0, p0.root[2]]) + np.array([0.0, 0.0, lift])
        return limp.moved(root=root, pitch=pitch, roll=roll), ("falling" if s < 1.0 else "on_floor")


# ---------------------------------------------------------------------------- timeline
@dataclass
class Timeline:
    segments: list[Segment]
    events: list[tuple[float, str]]
    dim: Dimensions
    absent: list[tuple[float, float]] = field(default_factory=list)  # [t0, t1) outside the scene

    def sample(self, t: float) -> tuple[Pose, str, bool]:
        """(pose, posture, present) at time t; present is False while the person is not in the scene."""
        seg = self.segments[-1]
        for s in self.segments:
            if t < s.t1:
                seg = s
                break
        pose, posture = seg.sample(t)
        present = not any(a <= t < b for a, b in self.absent)
        return pose, (posture if present else "absent"), present


def door_points(door, room) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(outside point, inside point, inward unit normal) of a door."""
    X, Y, _ = room.size
    wall_pt, inward = {
        "south": ((door.at, 0.0), (0.0, 1.0)), "north": ((door.at, Y), (0.0, -1.0)),
        "west": ((0.0, door.at), (1.0, 0.0)), "east": ((X, door.at), (-1.0, 0.0)),
    }[door.wall]
    w, n = np.array(wall_pt), np.array(inward)
    return w - DOOR_OUT * n, w + DOOR_IN * n, n


def _heading(v: np.ndarray, default: float) -> float:
    return float(np.arctan2(v[1], v[0])) if np.linalg.norm(v) > 1e-6 else default


def _seat_point(f, xy: np.ndarray, inset: float = 0.25) -> np.ndarray:
    lo = np.array(f.min[:2]) + min(inset, (f.max[0] - f.min[0]) / 2 - 1e-3)
    hi = np.array(f.max[:2]) - min(inset, (f.max[1] - f.min[1]) / 2 - 1e-3)
    return np.clip(xy, np.minimum(lo, hi), np.maximum(lo, hi))


class _Builder:
    """The person's state while the actions are compiled."""

    def __init__(self, person, room, duration_s: float):
        self.room, self.duration = room, duration_s
        self.dim = Dimensions.of(person.height, person.build)
        self.segments: list[Segment] = []
        self.events: list[tuple[float, str]] = []
        self.absent: list[tuple[float, float]] = []
        self.t = 0.0
        self.phase = 0.0
        if person.start is not None:
            self.state = "standing"
            self.pose = standing(person.start.at, np.radians(person.start.heading), self.dim)
        else:
            self.state = "absent"
            self.pose = standing((-10.0, -10.0), 0.0, self.dim)
            self.absent_since = 0.0
        self.support = None  # (furniture, where they stood before sitting / lying)
        self.fall_direction = "forward"

    @property
    def xy(self) -> np.ndarray:
        return self.pose.root[:2].copy()

    def add(self, seg: Segment) -> None:
        self.segments.append(seg)
        self.t = seg.t1
        self.pose = seg.end_pose

    def hold(self, duration: float, posture: str) -> None:
        if duration > 0:
            self.add(Still(self.t, self.t + duration, self.pose, posture))

    def blend(self, duration: float, keys: list[Pose], labels: list[str], ground: list[bool]) -> None:
        self.add(Blend(self.t, self.t + duration, [self.pose, *keys], labels, ground, self.dim))

    def turn_to(self, yaw: float, duration: float | None = None) -> None:
        d = abs((yaw - self.pose.yaw + np.pi) % (2 * np.pi) - np.pi)
        if d < 0.15 and duration is None:
            return
        self.blend(duration or max(0.25, d / STEP_TURN_RATE), [standing(self.xy, yaw, self.dim)], ["standing", "standing"], [True])

    def walk_to(self, target: np.ndarray, speed: float) -> None:
        v = target - self.xy
        dist = float(np.linalg.norm(v))
        if dist < 0.01:
            return
        self.turn_to(_heading(v, self.pose.yaw))
        stride = 0.8 * self.dim.height * min(1.0, max(0.5, speed / 1.2)) ** 0.5
        seg = Walk(self.t, self.t + dist / speed, self.xy, target.astype(float), _heading(v, self.pose.yaw), stride, self.phase, self.dim)
        self.phase = seg.phase(seg.t1) % (2 * np.pi)
        self.add(seg)

    def crossing_time(self, seg: Walk, wall_point: np.ndarray, normal: np.ndarray) -> float:
        """When a walk segment crosses a wall plane (by the hip centre)."""
        a = (seg.start - wall_point) @ normal
        b = (seg.end - wall_point) @ normal
        s = a / (a - b) if a != b else 0.0
        return seg.t0 + (seg.t1 - seg.t0) * float(np.clip(s, 0.0, 1.0))


def _require(b: _Builder, path: str, kind: str, *states: str) -> None:
    if b.state not in states:
        raise TimelineError(path, f"{kind} needs the person {' or '.join(states)}, but they are {b.state} at t={b.t:.1f}s")


def _in_room(room, xy, path: str) -> None:
    X, Y, _ = room.size
    if not (0.1 <= xy[0] <= X - 0.1 and 0.1 <= xy[1] <= Y - 0.1):
        raise TimelineError(path, f"({xy[0]:.2f}, {xy[1]:.2f}) is not inside the room [0, {X}] x [0, {Y}]")


def _furniture(room, fid: str, path: str):
    f = room.furniture_by_id(fid)
    if f is None:
        raise TimelineError(path, f"no furniture {fid!r} (furniture: {', '.join(x.id for x in room.furniture) or 'none'})")
    return f


def _door(room, did: str, path: str):
    d = room.door_by_id(did)
    if d is None:
        raise TimelineError(path, f"no door {did!r} (doors: {', '.join(x.id for x in room.doors) or 'none'})")
    return d


def _enter(b: _Builder, a, path: str) -> None:
    _require(b, path, "enter", "absent")
    out, inside, n = door_points(_door(b.room, a.door, path + ".door"), b.room)
    b.absent.append((b.absent_since, b.t))
    b.pose = standing(out, _heading(n, 0.0), b.dim)
    b.walk_to(inside, a.speed)
    b.events.append((b.crossing_time(b.segments[-1], out + DOOR_OUT * n, n), "entered"))
    b.state = "standing"


def _leave(b: _Builder, a, path: str) -> None:
    _require(b, path, "leave", "standing")
    out, inside, n = door_points(_door(b.room, a.door, path + ".door"), b.room)
    b.walk_to(inside, a.speed)
    b.walk_to(out, a.speed)
    b.events.append((b.crossing_time(b.segments[-1], out + DOOR_OUT * n, n), "left"))
    b.state, b.absent_since = "absent", b.t


def _sit(b: _Builder, a, path: str) -> None:
    _require(b, path, "sit", "standing")
    f = _furniture(b.room, a.on, path + ".on")
    seat = _seat_point(f, b.xy)
    yaw = _heading(b.xy - seat, b.pose.yaw)
    pose, feet_down = seated(seat, yaw, f.top, b.dim)
    b.turn_to(yaw)
    b.support = (f, b.xy)
    b.blend(a.transition_s, [pose], ["standing", "sitting"], [feet_down])
    b.hold(a.duration, "sitting")
    b.state = "sitting"


def _lie_down(b: _Builder, a, path: str) -> None:
    _require(b, path, "lie_down", "standing", "sitting")
    f = _furniture(b.room, a.on, path + ".on")
    centre = 0.5 * (np.array(f.min[:2]) + np.array(f.max[:2]))
    along_x = (f.max[0] - f.min[0]) >= (f.max[1] - f.min[1])
    length = max(f.max[0] - f.min[0], f.max[1] - f.min[1])
    if length < 0.75 * b.dim.height:
        raise TimelineError(path + ".on", f"{f.id!r} is {length:.2f} m long, too short to lie on for a {b.dim.height:.2f} m person")
    ret = b.support[1] if b.state == "sitting" else b.xy
    # feet towards the end nearer to where they stand, head to the other end
    axis = np.array([1.0, 0.0]) if along_x else np.array([0.0, 1.0])
    yaw = _heading(axis if (ret - centre) @ axis >= 0 else -axis, 0.0)
    lie = lying_on(centre, yaw, f.top, b.dim)
    if b.state == "standing":
        seat = _seat_point(f, b.xy)
        sit_pose, feet_down = seated(seat, _heading(b.xy - seat, b.pose.yaw), f.top, b.dim)
        b.blend(a.transition_s, [sit_pose, lie], ["standing", "sitting", "lying"], [feet_down, False])
    else:
        b.blend(a.transition_s, [lie], ["sitting", "lying"], [False])
    b.support = (f, ret)
    b.hold(a.duration, "lying")
    b.state = "lying"


def _stand_up(b: _Builder, a, path: str) -> None:
    _require(b, path, "stand_up", "sitting", "lying")
    f, ret = b.support
    up = standing(ret, b.pose.yaw, b.dim)
    if b.state == "sitting":
        b.blend(a.duration, [up], ["sitting", "standing"], [True])
    else:
        seat = _seat_point(f, ret)
        sit_pose, feet_down = seated(seat, _heading(ret - seat, b.pose.yaw), f.top, b.dim)
        b.blend(a.duration + 1.0, [sit_pose, up.moved(yaw=sit_pose.yaw)], ["lying", "sitting", "standing"], [False, feet_down])
    b.state, b.support = "standing", None


def _crouch(b: _Builder, a, path: str) -> None:
    _require(b, path, "crouch", "standing")
    down = crouched(b.xy, b.pose.yaw, a.style, b.dim)
    up = b.pose
    b.blend(a.down_s, [down], ["standing", "crouching"], [True])
    b.hold(a.hold, "crouching")
    b.blend(a.up_s, [up], ["crouching", "standing"], [True])


def _fall(b: _Builder, a, path: str) -> None:
    _require(b, path, "fall", "standing")
    direction = "right" if a.direction == "sideways" else a.direction
    seg = FallSeg(b.t, b.t + a.duration, b.pose, direction, b.dim)
    pts = sample_points(*skeleton(seg.sample(seg.t1)[0], b.dim), per_part=4)
    for f in b.room.furniture:
        for box in furniture_boxes(f):
            if f.kind != "table" and np.all((pts > box.lo + 0.03) & (pts < box.hi - 0.03), axis=1).any():
                raise TimelineError(path, f"falling {a.direction} at ({b.xy[0]:.2f}, {b.xy[1]:.2f}) would put the body through {f.id!r}")
    X, Y, _ = b.room.size
    if pts[:, 0].min() < 0.05 or pts[:, 1].min() < 0.05 or pts[:, 0].max() > X - 0.05 or pts[:, 1].max() > Y - 0.05:
        raise TimelineError(path, f"falling {a.direction} at ({b.xy[0]:.2f}, {b.xy[1]:.2f}) would put the body through a wall")
    b.events.append((b.t, "fall_start"))
    b.add(seg)
    b.events.append((b.t, "reached_floor"))
    b.state, b.fall_direction = "on_floor", direction


def _get_up(b: _Builder, a, path: str) -> None:
    _require(b, path, "get_up", "on_floor")
    xy, yaw = b.xy, b.pose.yaw
    keys = [floor_sit(xy, yaw, b.dim), kneeling(xy, yaw, b.dim), crouched(xy, yaw, "crouch", b.dim), standing(xy, yaw, b.dim)]
    b.blend(max(a.duration, 1.5), keys, ["on_floor", "getting_up", "getting_up", "getting_up", "standing"], [False, False, True, True])
    b.events.append((b.t, "got_up"))
    b.state = "standing"


def _walk(b: _Builder, a, path: str) -> None:
    _require(b, path, "walk", "standing")
    _in_room(b.room, a.to, path + ".to")
    b.walk_to(np.array(a.to, dtype=float), a.speed)


def _turn(b: _Builder, a, path: str) -> None:
    _require(b, path, "turn", "standing")
    yaw = np.radians(a.heading) if a.heading is not None else _heading(np.array(a.towards) - b.xy, b.pose.yaw)
    b.turn_to(float(yaw), a.duration)


def _stand(b: _Builder, a, path: str) -> None:
    _require(b, path, "stand", "standing")
    b.hold(a.duration, "standing")


def _lie(b: _Builder, a, path: str) -> None:
    _require(b, path, "lie", "on_floor", "lying")
    b.hold(a.duration, b.state)


def _wait(b: _Builder, a, path: str) -> None:
    duration = a.duration if a.duration is not None else a.until - b.t
    if duration < 0:
        raise TimelineError(path + ".until", f"the person's timeline is already at t={b.t:.1f}s")
    if b.state == "absent":
        b.t += duration
    else:
        b.hold(duration, b.state)


ACTIONS = {"enter": _enter, "leave": _leave, "walk": _walk, "turn": _turn, "stand": _stand, "sit": _sit, "stand_up": _stand_up,
           "crouch": _crouch, "lie_down": _lie_down, "fall": _fall, "lie": _lie, "get_up": _get_up, "wait": _wait}


def compile_person(person, room, duration_s: float) -> Timeline:
    """Turn a person's actions into a timeline; TimelineError names the action (``actions[i].kind``) at fault."""
    if person.start is None and (not person.actions or person.actions[0].kind not in ("enter", "wait")):
        raise TimelineError("start", "give a start position or begin the actions with enter (after an optional wait)")
    if person.start is not None:
        _in_room(room, person.start.at, "start.at")
    b = _Builder(person, room, duration_s)
    for i, action in enumerate(person.actions):
        ACTIONS[action.kind](b, action.params, f"actions[{i}].{action.kind}")
    end = max(b.t, duration_s) + 1.0
    if b.state == "absent":
        b.absent.append((b.absent_since, end))
    b.segments.append(Still(b.t, end, b.pose, "absent" if b.state == "absent" else b.state))
    return Timeline(b.segments, sorted(b.events), b.dim, b.absent)
