"""The articulated body: a pose (root, orientation, joint angles) -> solid capsules.

Body frame: x forward, y to the person's left, z up, origin at the hip-joint centre (the root).
Orientation: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``: pitch > 0 leans forward (face down at
+90 deg), roll > 0 tips to the person's right.  Leg angles are in the sagittal plane: hip
flexion swings the thigh forward, knee flexion folds the shin back; arm angles are absolute in
the pelvis frame (0 = hanging down, 90 deg = pointing forward).  Spine flexion leans the torso
forward from the hips.

Every body part is a capsule (segment a-b, radius r); a sphere is a capsule with a = b.
Proportions follow the usual anthropometric fractions of the height H.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

# capsule index -> name, and which clothing colour it wears
PARTS = (
    "head", "hair", "neck", "chest_left", "chest_right", "pelvis",
    "thigh_left", "thigh_right", "shin_left", "shin_right",
    "upper_arm_left", "upper_arm_right", "forearm_left", "forearm_right", "foot_left", "foot_right",
)
WEARS = ("skin", "hair", "skin", "shirt", "shirt", "trousers", "trousers", "trousers", "trousers", "trousers",
         "shirt", "shirt", "skin", "skin", "shoes", "shoes")
TORSO_PARTS = (3, 4)


@dataclass(frozen=True)
class Dimensions:
    """Segment lengths and radii in metres for a person of height H and build b."""

    height: float
    thigh: float
    shin: float
    foot_r: float
    hip_half_width: float
    torso_low: float  # chest capsule from this far above the hip joints ...
    torso_high: float  # ... to the neck base
    head_r: float
    head_above_neck: float
    shoulder_half_width: float
    upper_arm: float
    forearm: float
    radii: np.ndarray  # (16,) per part

    @classmethod
    def of(cls, height: float, build: float = 1.0) -> "Dimensions":
        H, b = height, build
        radii = np.array([
            0.063 * H, 0.066 * H, 0.030 * H * b, 0.058 * H * b, 0.058 * H * b, 0.064 * H * b,
            0.042 * H * b, 0.042 * H * b, 0.031 * H * b, 0.031 * H * b,
            0.026 * H * b, 0.026 * H * b, 0.021 * H * b, 0.021 * H * b, 0.026 * H, 0.026 * H,
        ])
        return cls(H, 0.245 * H, 0.245 * H, 0.026 * H, 0.055 * H * b ** 0.5, 0.06 * H, 0.30 * H, 0.063 * H,
                   0.115 * H, 0.115 * H * b ** 0.5, 0.17 * H, 0.19 * H, radii)

    @property
    def hip_height(self) -> float:
        """Hip-joint height when standing straight."""
        return self.thigh + self.shin + self.foot_r


@dataclass(frozen=True)
class Pose:
    root: np.ndarray  # (3,) hip-joint centre in the room frame
    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    spine: float = 0.0
    hip: tuple[float, float] = (0.0, 0.0)  # left, right
    knee: tuple[float, float] = (0.0, 0.0)
    shoulder: tuple[float, float] = (0.0, 0.0)
    elbow: tuple[float, float] = (0.15, 0.15)

    def moved(self, **kw) -> "Pose":
        return replace(self, **kw)


def _angle_lerp(a: float, b: float, s: float) -> float:
    d = (b - a + np.pi) % (2 * np.pi) - np.pi
    return a + d * s


def lerp(p: Pose, q: Pose, s: float) -> Pose:
    """Blend two poses (s = 0 gives p, 1 gives q); yaw takes the short way round."""
    mix = lambda a, b: tuple(x + (y - x) * s for x, y in zip(a, b))  # noqa: E731
    return Pose(p.root + (q.root - p.root) * s, _angle_lerp(p.yaw, q.yaw, s), p.pitch + (q.pitch - p.pitch) * s,
                p.roll + (q.roll - p.roll) * s, p.spine + (q.spine - p.spine) * s, mix(p.hip, q.hip),
                mix(p.knee, q.knee), mix(p.shoulder, q.shoulder), mix(p.elbow, q.elbow))


def rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


def _down(a: float) -> np.ndarray:
    """Unit vector in the sagittal plane: 0 = straight down, +90 deg = forward."""
    return np.array([np.sin(a), 0.0, -np.cos(a)])


def _up(a: float) -> np.ndarray:
    return np.array([np.sin(a), 0.0, np.cos(a)])


def skeleton(pose: Pose, dim: Dimensions) -> tuple[np.ndarray, np.ndarray]:
    """Capsule end points (16, 3) a and b in the room frame for this pose."""
    y = np.array([0.0, 1.0, 0.0])
    up = _up(pose.spine)
    neck = up * dim.torso_high
    head = neck + up * dim.head_above_neck
    hair = head + up * 0.012 * dim.height - np.array([1.0, 0, 0]) * 0.012 * dim.height
    chest_lo, chest_hi = up * dim.torso_low, neck - up * 0.03 * dim.height
    cw = 0.045 * dim.height * (dim.radii[3] / (0.058 * dim.height))  # chest capsules side by side
    a = np.zeros((16, 3))
    b = np.zeros((16, 3))
    a[0] = b[0] = head
    a[1] = b[1] = hair
    a[2], b[2] = neck, head
    a[3], b[3] = chest_lo + cw * y, chest_hi + cw * y
    a[4], b[4] = chest_lo - cw * y, chest_hi - cw * y
    a[5], b[5] = -0.5 * dim.hip_half_width * y, 0.5 * dim.hip_half_width * y
    shoulder_line = neck - up * 0.035 * dim.height
    for side, sgn in ((0, 1.0), (1, -1.0)):
        hip = sgn * dim.hip_half_width * y
        knee = hip + dim.thigh * _down(pose.hip[side])
        ankle = knee + dim.shin * _down(pose.hip[side] - pose.knee[side])
        toe = ankle + 0.10 * dim.height * _down(pose.hip[side] - pose.knee[side] + np.pi / 2)
        a[6 + side], b[6 + side] = hip, knee
        a[8 + side], b[8 + side] = knee, ankle
        a[14 + side], b[14 + side] = ankle, toe
        sh = shoulder_line + sgn * dim.shoulder_half_width * y
        elbow = sh + dim.upper_arm * _down(pose.shoulder[side])
        a[10 + side], b[10 + side] = sh, elbow
        a[12 + side], b[12 + side] = elbow, elbow + dim.forearm * _down(pose.shoulder[side] + pose.elbow[side])
    R = rotation(pose.yaw, pose.pitch, pose.roll)
    return a @ R.T + pose.root, b @ R.T + pose.root


def grounded(pose: Pose, dim: Dimensions, floor: float = 0.0) -> Pose:
    """The same pose lifted or lowered so that the lowest foot touches the floor."""
    a, b = skeleton(pose, dim)
    low = min(a[8:10, 2].min(), b[8:10, 2].min(), b[14:16, 2].min()) - dim.foot_r
    return pose.moved(root=pose.root + np.array([0.0, 0.0, floor - low]))


@dataclass(frozen=True)
class BodyPoints:
    """Ground-truth points of one posed body (room frame)."""

    torso: np.ndarray  # middle of the chest/belly segment
    centroid: np.ndarray  # volume-weighted mean of all parts
    head: np.ndarray


def capsule_volumes(a: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(b - a, axis=1)
    return np.pi * r * r * length + 4.0 / 3.0 * np.pi * r ** 3


def body_points(a: np.ndarray, b: np.ndarray, dim: Dimensions) -> BodyPoints:
    parts = np.r_[0, 2:16]  # the hair cap overlaps the head: leave it out
    vol = capsule_volumes(a[parts], b[parts], dim.radii[parts])
    centres = 0.5 * (a[parts] + b[parts])
    centroid = (vol[:, None] * centres).sum(0) / vol.sum()
    torso = 0.25 * (a[3] + b[3] + a[4] + b[4])
    return BodyPoints(torso, centroid, a[0].copy())


def sample_points(a: np.ndarray, b: np.ndarray, per_part: int = 3) -> np.ndarray:
    """Points along every part's axis (for field-of-view checks), (16 * per_part, 3)."""
    s = np.linspace(0.0, 1.0, per_part)[None, :, None]
    return (a[:, None] + (b - a)[:, None] * s).reshape(-1, 3)
