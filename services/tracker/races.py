"""Tracking races (paper III-B): one population of 3D individuals per person.

All races have the same number of individuals, so the population is one (R, M, 3) array and
every operator (elitism, thermal noise, weighted position) works on all races at once.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..common.schema import ColourModel


@dataclass
class RaceInfo:
    """Per-race bookkeeping that is not part of the numeric population."""

    id: int
    born: float
    colour: ColourModel | None = None
    colour_learned_at: float = -np.inf
    colour_tried_at: float = -np.inf
    quality: float = -1.0  # smoothed best fitness (exponential, ~10 iterations); -1 before the first
    colour_rejected: int = 0  # models dropped for matching too much of the room
    low_since: float | None = None  # best fitness under the death threshold since
    unseen_since: float | None = None  # ... the same, also while the masks are unreliable (a lighting change): no evidence of where the person is
    confirmed: bool = False
    good_since: float | None = None
    cameras: list[str] = field(default_factory=list)
    top: float | None = None  # smoothed height of the top of the person (m)
    anchor: np.ndarray | None = None  # where the race became still (no motion support), x-y
    person: dict[str, tuple[int, int, int, int]] = field(default_factory=dict)  # camera -> image box of the person
    stature: float | None = None  # the person's height, learned from the top while they walk (m)
    stature_samples: int = 0  # ... over this many frames
    centre: np.ndarray | None = None  # x-y of the middle of the person's hull (centre probe), None: not probed
    body: np.ndarray | None = None  # a person lying down: x0, y0, x1, y1 of their body on the floor (lying probe), else None
    head: np.ndarray | None = None  # ... and the x-y of its head end (None: only guessed from the profile)
    guess: np.ndarray | None = None  # ... the profile's guess of it, held ...
    guess_against: int = 0  # ... until the profile has disagreed this many frames in a row
    body_z: float | None = None  # ... the middle of its hull in height (probe points inside it, smoothed as the top)
    body_seen: tuple[float, np.ndarray, float, np.ndarray] | None = None  # when the lying probe last found the body, its torso x-y, the top then and its box
    body_top: float | None = None  # the top while it finds it, smoothed over body.hold_s (a top rising off it: getting up)
    stood: np.ndarray | None = None  # x-y where the person last stood (top near their stature) ...
    stood_t: float = -np.inf  # ... and when
    seat: float | None = None  # the height of the seat under an upright, still person (the bottom of their hull under the chest, smoothed); None: none found ...
    sitting: float = 0.0  # ... how far the person is taken to sit on it, 0-1 (frames that found them on it, smoothed) ...
    seat_top: float | None = None  # ... their top while found on it (smoothed) ...
    seat_t: float = -np.inf  # ... and when it was last probed
    stooped: bool = False  # bending down (stoop probe): the top is their back, not their head
    walked: bool = False  # walked upright for body.walked_frames frames (stature samples): a person, not a ghost
    travelled: bool = False  # ... and got body.travelled_m from where it began to: it went somewhere
    sank: bool = False  # a stature sample came while the top sank (body.walk_top_speed): a sit-down, not a walk
    rising_t: float = -np.inf  # when the top last rose faster than body.walk_top_speed (getting up)
    walk_from: np.ndarray | None = None  # x-y of the race at its first stature sample (where its walk is measured from)
    walk_box: np.ndarray | None = None  # x0, y0, x1, y1 on the floor of everywhere the race has been since walk_from
    ghost_seen: dict[int, float] = field(default_factory=dict)  # camera index -> when capture last healed a ghost blob under the race
    moved_t: np.ndarray | None = None  # (C,) when each camera last had motion at the race's position

    @property
    def lying(self) -> bool:
        return self.body is not None

    def body_found_within(self, t: float, s: float) -> bool:
        """The lying probe found this race's body in the last ``s`` seconds (at ``t``)."""
        return self.body_seen is not None and t - self.body_seen[0] <= s

    def sat_up_from(self, t: float, s: float, rise: float) -> np.ndarray | None:
        """The box (x0, y0, x1, y1) of the body lying down this race found in the last ``s`` seconds and
        is rising off (its top rising as someone gets up, in the last ``s`` seconds, and ``rise`` over the
        body's: someone sitting up, whose legs are still where the body was); None (lying now, the body
        only missed for a moment, or a race sinking onto a body it took over from another: lying down)."""
        if self.body is not None or not self.body_found_within(t, s) or self.top is None or t - self.rising_t > s:
            return None
        level = self.body_seen[2] if self.body_top is None else self.body_top
        return self.body_seen[3] if self.top > level + rise else None


class Races:
    """The tracking races of a room."""

    def __init__(self, size: int, lo: np.ndarray, hi: np.ndarray, first_id: int = 1):
        if size < 2:
            raise ValueError(f"a race needs at least 2 individuals, got {size}")
        self.size = size
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.pop = np.zeros((0, size, 3))
        self.fit = np.zeros((0, size))
        self.info: list[RaceInfo] = []
        self.position = np.zeros((0, 3))  # (R, 3) fitness-weighted mean of each race
        self.velocity = np.zeros((0, 3))  # (R, 3) smoothed, m/s
        self._last_t: float | None = None
        self._next_id = int(first_id)
        self._ids: np.ndarray | None = None
        self._individual_ids: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.info)

    @property
    def ids(self) -> np.ndarray:
        """(R,) race ids, increasing (races are appended in order of birth)."""
        if self._ids is None:
            self._ids = np.array([r.id for r in self.info], np.int64)
        return self._ids

    def individual_ids(self) -> np.ndarray:
        """(R * M,) the race id of every individual of the flattened population."""
        if self._individual_ids is None:
            self._individual_ids = np.repeat(self.ids, self.size)
        return self._individual_ids

    def _changed(self) -> None:
        self._ids = self._individual_ids = None

    def positions(self) -> np.ndarray:
        return self.position

    def found(self, seeds: np.ndarray, t: float, rng: np.random.Generator, sigma: np.ndarray) -> RaceInfo:
        """A new race from seed individuals (the best first), filled up with thermal noise around them."""
        seeds = np.asarray(seeds, float)[: self.size]
        fill = self.size - len(seeds)
        if fill:
            parents = seeds[rng.integers(0, len(seeds), fill)]
            seeds = np.concatenate([seeds, self._clip(parents + rng.normal(0.0, 1.0, (fill, 3)) * sigma)])
        info = RaceInfo(self._next_id, t)
        self._next_id += 1
        self.pop = np.concatenate([self.pop, seeds[None]])
        self.fit = np.concatenate([self.fit, np.zeros((1, self.size))])
        self.position = np.concatenate([self.position, seeds[:1]])
        self.velocity = np.concatenate([self.velocity, np.zeros((1, 3))])
        self.info.append(info)
        self._changed()
        return info

    def remove(self, keep: np.ndarray) -> list[RaceInfo]:
        """Keep the races where ``keep`` is True; return the removed ones."""
        gone = [r for r, k in zip(self.info, keep) if not k]
        self.pop, self.fit = self.pop[keep], self.fit[keep]
        self.position, self.velocity = self.position[keep], self.velocity[keep]
        self.info = [r for r, k in zip(self.info, keep) if k]
        self._changed()
        return gone

    def update_positions(self, t: float, floor: float, power: float = 1.0) -> None:
        """Race position = fitness-weighted mean of its individuals (paper III-B).

        Individuals at the fitness floor (no support in any camera) get no weight, so they do not
        bias the estimate; ``power`` > 1 concentrates the weight on the fittest.
        """
        if not self.info:
            return
        w = np.maximum(self.fit - floor, 0.0)
        if power != 1.0:
            w = w ** power
        total = w.sum(axis=1)[:, None]
        mean = np.matmul(w[:, None, :], self.pop)[:, 0] / np.maximum(total, 1e-12)
        pos = np.where(total > 0, mean, self.position)
        if self._last_t is not None and t > self._last_t:
            dt = t - self._last_t
            a = min(1.0, dt / 0.5)  # ~0.5 s smoothing
            self.velocity = (1 - a) * self.velocity + a * (pos - self.position) / dt
        self.position = pos
        self._last_t = t

    def confine(self, radius: float, still_radius: float) -> None:
        """Individuals that strayed further than ``radius`` (x-y) from their race get no fitness,
        so a race cannot stretch over two people (they are bred away in the next generation).
        A still race (colour alone carries it) is held within ``still_radius`` of its anchor:
        colour can keep a track where its person stopped, but not move it."""
        if not self.info:
            return
        d = self.pop[:, :, :2] - self.position[:, None, :2]
        self.fit[(d * d).sum(axis=2) > radius * radius] = 0.0
        for r, info in enumerate(self.info):
            if info.anchor is not None:
                a = self.pop[r, :, :2] - info.anchor
                self.fit[r, (a * a).sum(axis=1) > still_radius * still_radius] = 0.0

    def inject(self, explorers: np.ndarray, fitness: np.ndarray, radius: float) -> None:
        """Explorers near a race replace its worst individuals when they are fitter (paper III-A).

        Each explorer goes to its nearest race (x-y, within ``radius``); a race takes at most a
        quarter of its size per iteration, its best candidates against its worst individuals.
        """
        if not self.info or not len(explorers):
            return
        cand = np.flatnonzero(fitness > max(float(self.fit.min()), 0.5))  # explorers that could win a slot and mean something
        if not len(cand):
            return
        diff = explorers[None, cand, :2] - self.position[:, None, :2]
        d2 = (diff * diff).sum(axis=2)  # (R, candidates)
        nearest = d2.argmin(axis=0)
        near = d2[nearest, np.arange(len(cand))] < radius * radius
        cand, race = cand[near], nearest[near]
        if not len(cand):
            return
        fit = fitness[cand]
        order = np.lexsort((-fit, race))
        cand, race, fit = cand[order], race[order], fit[order]
        rank = np.arange(len(cand)) - np.searchsorted(race, race)
        take = rank < self.size // 4
        cand, race, fit, rank = cand[take], race[take], fit[take], rank[take]
        slot = np.argsort(self.fit, axis=1)[race, rank]  # the rank-th worst individual of that race
        better = fit > self.fit[race, slot]
        self.pop[race[better], slot[better]] = explorers[cand[better]]
        self.fit[race[better], slot[better]] = fit[better]

    def next_generation(self, rng: np.random.Generator, elite_fraction: float, sigma: np.ndarray, floor: float,
                        drift: np.ndarray | None = None) -> None:
        """Elitism + thermal noise: the best pass unchanged, the rest are Gaussian perturbations of
        elite parents chosen in proportion to their fitness."""
        R, M = self.fit.shape
        if R == 0:
            return
        n_elite = max(1, int(round(M * elite_fraction)))
        n_child = M - n_elite
        elite_idx = np.argpartition(-self.fit, n_elite - 1, axis=1)[:, :n_elite] if n_elite < M else np.broadcast_to(np.arange(M), (R, M))
        rows = np.arange(R)[:, None]
        elite = self.pop[rows, elite_idx]  # (R, E, 3)
        elite_fit = self.fit[rows, elite_idx]
        # parents in proportion to fitness: one search in the races' concatenated CDFs
        w = np.maximum(elite_fit - floor, 0.0) + 1e-9
        cdf = np.cumsum(w / w.sum(axis=1, keepdims=True), axis=1) + np.arange(R)[:, None]
        u = rng.random((R, n_child)) + np.arange(R)[:, None]
        parent = np.minimum(np.searchsorted(cdf.ravel(), u.ravel()), R * n_elite - 1)
        children = elite.reshape(-1, 3)[parent].reshape(R, n_child, 3)
        children += rng.standard_normal(children.shape) * sigma
        if drift is not None:
            children += drift[:, None, :]
        self.pop = np.concatenate([elite, self._clip(children)], axis=1)
        self.fit = np.concatenate([elite_fit, np.zeros((R, n_child))], axis=1)

    def _clip(self, pts: np.ndarray) -> np.ndarray:
        return np.minimum(np.maximum(pts, self.lo), self.hi)
