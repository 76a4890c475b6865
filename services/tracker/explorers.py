"""The explorer race (paper III-A): random mutation over the room volume plus abduction along
the back-projected rays of motion pixels (Fig. 2)."""
from __future__ import annotations

import numpy as np

from ..common.camera import Camera


def ray_box(origin: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit distances of rays (origin (3,), dirs (N, 3)) through the box [lo, hi].

    Rays that miss get t_near > t_far.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t0 = (lo - origin) * inv
        t1 = (hi - origin) * inv
    tmin = np.nanmax(np.minimum(t0, t1), axis=1)
    tmax = np.nanmin(np.maximum(t0, t1), axis=1)
    return np.maximum(tmin, 0.0), tmax


class Explorers:
    """Generates the explorer population of one iteration."""

    def __init__(self, cameras: list[Camera], lo: np.ndarray, hi: np.ndarray, size: int, abduction_fraction: float):
        if size < 1:
            raise ValueError(f"explorer race size must be positive, got {size}")
        if not 0.0 <= abduction_fraction <= 1.0:
            raise ValueError(f"abduction_fraction must be within [0, 1], got {abduction_fraction}")
        self.cameras = cameras
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.size = size
        self.abduction_fraction = abduction_fraction
        self._o = np.zeros((0, 3))

    def set_motion(self, motion: list[np.ndarray | None], rng: np.random.Generator, pool: int = 4096) -> None:
        """Prepare the abduction rays of the current masks: a random sample of each camera's motion
        pixels, back-projected once per frame (not once per iteration) and cut to the room."""
        origins, dirs, near, far = [], [], [], []
        for cam, m in zip(self.cameras, motion):
            px = np.flatnonzero(m) if m is not None else np.zeros(0, np.int64)
            if not px.size:
                continue
            pick = px[rng.integers(0, px.size, min(pool, 4 * px.size))]
            uv = np.column_stack([pick % cam.width, pick // cam.width]).astype(float) + rng.uniform(-0.5, 0.5, (len(pick), 2))
            o, d = cam.rays(uv)
            t0, t1 = ray_box(o, d, self.lo, self.hi)
            hit = t1 > t0
            origins.append(np.broadcast_to(o, (int(hit.sum()), 3)))
            dirs.append(d[hit])
            near.append(t0[hit])
            far.append(t1[hit])
        if origins:
            self._o, self._d = np.concatenate(origins), np.concatenate(dirs)
            self._t0 = np.concatenate(near)
            self._span = np.concatenate(far) - self._t0
        else:
            self._o = np.zeros((0, 3))

    def generate(self, rng: np.random.Generator) -> np.ndarray:
        """(size, 3) explorers: abduction along motion rays, uniform random mutation for the rest."""
        n_abd = int(round(self.size * self.abduction_fraction)) if len(self._o) else 0
        out = np.empty((self.size, 3))
        if n_abd:
            i = rng.integers(0, len(self._o), n_abd)
            depth = self._t0[i] + rng.random(n_abd) * self._span[i]  # uniform along the ray inside the room
            out[:n_abd] = self._o[i] + depth[:, None] * self._d[i]
        out[n_abd:] = self.lo + rng.random((self.size - n_abd, 3)) * (self.hi - self.lo)  # random mutation
        return out
