"""Fitness of 3D individuals from the masks of every camera (paper III-C, eqs. 1, 2, 4, 5).

An individual (X, Y, Z) is projected into each camera; the number of motion pixels ``k`` (and
colour pixels ``c`` of its race) in a ``n x n`` neighbourhood (paper: 5 x 5) of the projection
is read from integral images in O(1), and

    P(mov | img_m)   = max(1, k) / n^2                 (eq. 2)
    P(color | img_m) = max(1, c) / n^2                 (eq. 5)
    h = mean over cameras of P(mov)                    (explorers, eq. 1)
    h = mean over cameras of (P(mov) + P(color)) / 2   (tracking races, eq. 4)

The paper sums over cameras; we average over the cameras that *see* the point (projection
inside the image) so fitness stays in [0, 1] whatever the number of cameras, and a camera that
is offline simply does not vote.  For tracking races the single worst camera of a point seen
by four or more is left out (``drop_worst``): a person hidden behind the sofa in one view, or
a camera whose mask is momentarily wrong, then does not pull a good hypothesis down.
Explorers, which found new races, always need every camera that sees them to agree.

Speed: masks are remapped once per frame to ideal pinhole images (lens distortion removed), so
projecting N individuals into C cameras is one (C, 3, 4) x (4, N) product; the integral images
are padded by n // 2 so a box sum is four gathers without clipping.  Everything is vectorised
over individuals and cameras.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..common.camera import Camera


@dataclass
class Scores:
    """Per-camera results for N individuals: (C, N) arrays, and ideal-image pixels u, v (C, N).

    ``p_col``/``has_colour`` cover only the individuals from ``colour_from`` on (tracking races;
    explorers have no colour): (C, N - colour_from).
    """

    p_mov: np.ndarray
    p_col: np.ndarray | None
    has_colour: np.ndarray | None
    seen: np.ndarray
    u: np.ndarray
    v: np.ndarray
    colour_from: int = 0

    def uv(self, cols) -> np.ndarray:
        """Ideal-image pixels of the individuals ``cols`` as floats: (C, len(cols), 2)."""
        return np.stack([self.u[:, cols], self.v[:, cols]], axis=-1).astype(float)


class CameraRig:
    """The calibrated cameras of one room, stacked for batched projection into ideal images."""

    def __init__(self, cameras: dict[str, Camera]):
        if not cameras:
            raise ValueError("a room needs at least one camera")
        self.ids = list(cameras)
        self.cameras = [cameras[i] for i in self.ids]
        self.P = np.stack([c.K @ np.column_stack([c.R, c.tvec]) for c in self.cameras])  # (C, 3, 4)
        self.size = np.array([[c.width, c.height] for c in self.cameras])  # (C, 2)
        self.usize = self.size.astype(np.uint64)
        self.ideal = [Camera(c.K, np.zeros(0), c.rvec, c.tvec, c.width, c.height) for c in self.cameras]
        self._maps = []
        for c in self.cameras:
            if c.dist.size and np.any(c.dist):
                self._maps.append(cv2.initUndistortRectifyMap(c.K, c.dist, None, c.K, (c.width, c.height), cv2.CV_16SC2))
            else:
                self._maps.append(None)

    def undistort(self, c: int, mask: np.ndarray) -> np.ndarray:
        """A camera's mask seen through the ideal (distortion-free) pinhole of the same K."""
        m = self._maps[c]
        if m is None:
            return mask
        return cv2.remap(mask.view(np.uint8), m[0], m[1], cv2.INTER_NEAREST).view(bool)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 3) -> integer ideal-image pixels u, v (C, N) and in-image flags (C, N)."""
        hom = np.empty((4, len(points)))
        hom[:3] = points.T
        hom[3] = 1.0
        q = self.P @ hom  # (C, 3, N)
        z = q[:, 2]
        front = z > 1e-3
        zs = np.where(front, z, 1.0)
        u = np.rint(q[:, 0] / zs)
        v = np.rint(q[:, 1] / zs)
        u, v = u.astype(np.int64), v.astype(np.int64)
        # one unsigned comparison per axis: negative pixels wrap round to huge values
        inside = front & (u.view(np.uint64) < self.usize[:, 0:1]) & (v.view(np.uint64) < self.usize[:, 1:2])
        return u, v, inside

    def project_image(self, c: int, points: np.ndarray) -> np.ndarray:
        """Pixels in the camera's real (distorted) image, for what capture reads (ROIs, cells)."""
        return self.cameras[c].project(points).uv


class MaskIntegrals:
    """Padded integral images of every camera's current masks, concatenated into one flat array.

    Slot (camera c, layer l): layer 0 is motion, layer k >= 1 the colour mask of the k-th race.
    """

    def __init__(self, rig: CameraRig, n: int):
        self.rig = rig
        self.n = n
        self.flat = np.zeros(1, np.int32)
        self.offset = np.full((len(rig.ids), 1), -1, np.int64)  # (C, layers)
        self.stride = rig.size[:, 0:1] + n  # padded width + 1
        self.layers: dict[int, int] = {}
        self._ids = np.zeros(0, np.int64)

    def update(self, motion: list[np.ndarray | None], colour: dict[int, list[np.ndarray | None]]) -> None:
        races = sorted(colour)
        self.layers = {r: i + 1 for i, r in enumerate(races)}
        self._ids = np.array(races, np.int64)
        half = self.n // 2
        offset = np.full((len(self.rig.ids), 1 + len(races)), -1, np.int64)
        chunks, pos = [], 0
        for c in range(len(self.rig.ids)):
            for layer, mask in enumerate([motion[c], *(colour[r][c] for r in races)]):
                if mask is None:
                    continue
                m = self.rig.undistort(c, np.ascontiguousarray(mask, dtype=bool)).view(np.uint8)
                ii = cv2.integral(cv2.copyMakeBorder(m, half, half, half, half, cv2.BORDER_CONSTANT, value=0))
                chunks.append(ii.ravel())
                offset[c, layer] = pos
                pos += ii.size
        self.flat = np.concatenate(chunks).astype(np.int32) if chunks else np.zeros(1, np.int32)
        self.offset = offset

    def layer_of(self, race: np.ndarray) -> np.ndarray:
        """Colour layer per individual from its race id (-1 when the race has no colour masks)."""
        if not len(self._ids) or race.size == 0:
            return np.full(race.shape, -1, np.int64)
        pos = np.clip(np.searchsorted(self._ids, race), 0, len(self._ids) - 1)
        return np.where(self._ids[pos] == race, pos + 1, -1)

    def counts(self, pix: np.ndarray, off: np.ndarray | None = None) -> np.ndarray:
        """n x n box sums at flat pixel indices ``pix`` (C, N) of the slots ``off`` (C, N)
        (``off`` None: ``pix`` already includes the slot offsets)."""
        f, n, s = self.flat, self.n, self.stride
        i = pix if off is None else off + pix
        return f[i + (n * s + n)] - f[i + n] - f[i + n * s] + f[i]


class FitnessModel:
    """Evaluates individuals of the explorer race (motion only) and of tracking races (motion + colour)."""

    def __init__(self, rig: CameraRig, neighbourhood: int = 5, drop_worst: bool = True):
        if neighbourhood < 1 or neighbourhood % 2 == 0:
            raise ValueError(f"neighbourhood must be an odd number of pixels, got {neighbourhood}")
        self.rig = rig
        self.n = neighbourhood
        self.area = float(neighbourhood * neighbourhood)
        self.drop_worst = drop_worst
        self.integrals = MaskIntegrals(rig, neighbourhood)
        self.active = np.zeros(len(rig.ids), bool)  # cameras with a current motion mask

    def set_masks(self, motion: list[np.ndarray | None], colour: dict[int, list[np.ndarray | None]]) -> None:
        self.active = np.array([m is not None for m in motion])
        self.integrals.update(motion, colour)

    def evaluate(self, points: np.ndarray, race: np.ndarray | None = None, colour_from: int = 0) -> Scores:
        """points: (N, 3); race: (N - colour_from,) race id of the individuals from ``colour_from``
        on, which get colour as well as motion (the first ``colour_from`` are explorers: motion only)."""
        u, v, inside = self.rig.project(points)
        ig = self.integrals
        seen = inside & self.active[:, None] & (ig.offset[:, 0:1] >= 0)
        if not seen.any():  # no camera has a mask (all offline or settling)
            zero = np.zeros(seen.shape)
            return Scores(zero + 1.0 / self.area, None, None, seen, u, v, colour_from)
        pix = v * ig.stride + u
        k = ig.counts(np.where(seen, pix + ig.offset[:, 0:1], 0))  # unseen: slot 0, pixel 0 (ignored)
        p_mov = np.maximum(1, k) / self.area  # eq. 2
        p_col = has_colour = None
        if race is not None and ig.layers:
            layer = ig.layer_of(np.asarray(race, np.int64))
            off = np.where(layer >= 0, ig.offset[:, np.maximum(layer, 0)], -1)  # (C, N - colour_from)
            has_colour = seen[:, colour_from:] & (off >= 0)
            c = ig.counts(np.where(has_colour, pix[:, colour_from:] + off, 0))
            p_col = np.maximum(1, c) / self.area  # eq. 5
        return Scores(p_mov, p_col, has_colour, seen, u, v, colour_from)

    def explorer_fitness(self, s: Scores, sl: slice) -> np.ndarray:
        """Eq. 1 averaged over the cameras that see each explorer."""
        return combine(s.p_mov[:, sl], s.seen[:, sl], False)

    def race_support(self, s: Scores, sl: slice) -> np.ndarray:
        """(C, N) per-camera eq. 4; a camera without a colour mask for the race (greyscale camera,
        model not applied yet) votes with motion alone; 0 where the camera does not see it."""
        p_mov = s.p_mov[:, sl]
        if s.p_col is None:
            per_cam = p_mov
        else:
            start = 0 if sl.start is None else sl.start
            if start < s.colour_from:
                raise ValueError(f"race support asked from individual {start}, colour starts at {s.colour_from}")
            cs = slice(start - s.colour_from, None if sl.stop is None else sl.stop - s.colour_from)
            per_cam = np.where(s.has_colour[:, cs], 0.5 * (p_mov + s.p_col[:, cs]), p_mov)
        return np.where(s.seen[:, sl], per_cam, 0.0)

    def race_fitness(self, s: Scores, sl: slice) -> np.ndarray:
        """Eq. 4 combined over the cameras that see each individual."""
        return combine(self.race_support(s, sl), s.seen[:, sl], self.drop_worst)


def combine(values: np.ndarray, seen: np.ndarray, drop_worst: bool) -> np.ndarray:
    """Mean over the cameras that see each point, optionally without the worst of four or more."""
    v = np.where(seen, values, 0.0)
    n = seen.sum(axis=0)
    total = v.sum(axis=0)
    if drop_worst and len(values) >= 4:
        drop = n >= 4
        total = np.where(drop, total - np.where(seen, values, np.inf).min(axis=0), total)
        n = n - drop
    return np.where(n > 0, total / np.maximum(n, 1), 0.0)
