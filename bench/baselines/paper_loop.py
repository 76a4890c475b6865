"""Baseline: the 2009 evolutive tracker as the paper writes it, one Python loop per individual.

This is deliberately *not* vectorised: every individual is projected into every camera with
scalar arithmetic and its 5 x 5 neighbourhood is counted on the mask where it lands, one
individual after the other, the way section III describes the algorithm (and the way a direct
port of it is written).  It exists to measure what ``services.tracker`` (batched projection,
integral images, all races in one array) gains over it on the same masks: see :func:`speed`.

Per iteration (paper section III, parameter values from ``TrackerParams``, the paper's defaults):
1. explorer race (III-A): ``explorers`` (400) new individuals, ``abduction_fraction`` of them
   placed uniformly in depth along the back-projected ray of a random motion pixel of a random
   camera (Fig. 2), the rest uniform in the room (random mutation); each gets the motion
   fitness of eqs. 1-2;
2. tracking races (III-B): every individual of every race gets eq. 4 (motion, eq. 2, and the
   race's colour, eq. 5, where capture sent that race's colour mask; motion alone elsewhere);
   the race's position is the fitness-weighted mean of its individuals;
3. explorers within ``cover_radius_m`` (x-y) of a race replace its worst individual when fitter;
4. a race whose best individual is under ``death_threshold`` disappears; two races closer than
   ``merge_radius_m`` (x-y) become one, the fitter (the paper has one race per person and
   "if both persons walk together ... a single person", without saying how: this is the
   simplest rule that does it);
5. the fittest explorer over ``birth_threshold`` that no race covers founds a race of
   ``race_size`` (50): the explorers around it plus thermal noise;
6. next generation of each race: elitism (the best ``elite_fraction`` pass unchanged) and
   thermal noise (Gaussian ``thermal_sigma_m`` around a random elite individual).
Colour (III-D), once per set of masks: a race without colour learns it from the HSV histograms
of the motion pixels where its individuals project, and re-learns it every
``colour_relearn_s`` from its fittest individuals' image region (``services.tracker.colour``,
the same histogram code as ours; capture turns the models into colour masks).

Eqs. 1 and 4 are the paper's sums over cameras, divided by the number of cameras voting (a
constant for a rig, so the thresholds of ``TrackerParams``, on a 0-1 scale, keep their meaning);
a camera that does not see the point adds nothing to the sum, so, as in the paper, a point seen
by few cameras cannot be very fit.  (Our tracker averages over the cameras that see the point
and asks for ``birth_min_cameras`` instead.)  A camera without a mask, or whose mask says
nothing (capture still learning its background, or re-learning it after a lighting change),
does not vote; with no camera voting the step runs no iteration.  Everything our tracker adds to
the paper (confirmation, minimum views, claims, merging, still anchors, dropping the worst
camera, the torso height model, velocity lead) is left out: the published point is the paper's
fitness-weighted mean (the middle of the visual hull, well below the torso of an upright person).

Same interface as ``services.tracker.core.TrackerCore``: ``step(t, frames)`` with one
:class:`~services.common.schema.MaskFrame` per camera returns a ``TrackerOutput``, so it runs
inside ``RoomPipeline`` (see ``bench.baselines.common.Scene``), and :func:`speed` times it on the
masks ``bench/bench_tracker.py speed`` synthesises.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

import cv2
import numpy as np

from services.common import colour as hsv
from services.common.camera import Camera
from services.common.config import Room, TrackerParams
from services.common.schema import ColourModel, MaskFrame, Track
from services.tracker import colour
from services.tracker.core import TrackerOutput


class _Cam:
    """One camera's calibration as plain floats, for projecting one point at a time."""

    def __init__(self, cid: str, cam: Camera):
        d = np.zeros(5)
        n = min(5, cam.dist.size)
        d[:n] = cam.dist[:n]
        if cam.dist.size > 5 and np.any(cam.dist[5:]):
            raise ValueError(f"camera {cid}: the loop baseline projects with the 5-coefficient distortion model "
                             f"(k1, k2, p1, p2, k3); this calibration has {cam.dist.size} coefficients, non-zero beyond the fifth")
        self.id = cid
        self.camera = cam
        self.k1, self.k2, self.p1, self.p2, self.k3 = (float(v) for v in d)
        self.distorted = bool(np.any(d))
        self.fx, self.skew, self.cx = (float(v) for v in cam.K[0])
        self.fy, self.cy = float(cam.K[1, 1]), float(cam.K[1, 2])
        self.r = [float(v) for v in cam.R.ravel()]
        self.t = [float(v) for v in cam.tvec]
        self.origin = [float(v) for v in cam.center]
        self.width, self.height = cam.width, cam.height

    def project(self, x: float, y: float, z: float) -> tuple[int, int] | None:
        """The pixel (u, v) of the real image a world point falls on, or None outside the image."""
        r, t = self.r, self.t
        zc = r[6] * x + r[7] * y + r[8] * z + t[2]
        if zc <= 1e-6:
            return None
        xn = (r[0] * x + r[1] * y + r[2] * z + t[0]) / zc
        yn = (r[3] * x + r[4] * y + r[5] * z + t[1]) / zc
        if self.distorted:
            r2 = xn * xn + yn * yn
            radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
            xd = xn * radial + 2.0 * self.p1 * xn * yn + self.p2 * (r2 + 2.0 * xn * xn)
            yn = yn * radial + self.p1 * (r2 + 2.0 * yn * yn) + 2.0 * self.p2 * xn * yn
            xn = xd
        u = self.fx * xn + self.skew * yn + self.cx
        v = self.fy * yn + self.cy
        if u < -0.5 or v < -0.5 or u >= self.width - 0.5 or v >= self.height - 0.5:
            return None
        return int(u + 0.5), int(v + 0.5)

    def ray(self, u: float, v: float) -> tuple[float, float, float]:
        """Unit world direction of the ray through pixel (u, v)."""
        if self.distorted:
            xn, yn = (float(a) for a in cv2.undistortPoints(np.array([[[u, v]]], np.float64), self.camera.K, self.camera.dist)[0, 0])
        else:
            yn = (v - self.cy) / self.fy
            xn = (u - self.cx - self.skew * yn) / self.fx
        r = self.r  # world direction = R^T (xn, yn, 1)
        dx = r[0] * xn + r[3] * yn + r[6]
        dy = r[1] * xn + r[4] * yn + r[7]
        dz = r[2] * xn + r[5] * yn + r[8]
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        return dx / n, dy / n, dz / n


@dataclass
class _Race:
    id: int
    born: float
    pop: list[list[float]]  # race_size individuals, [x, y, z]
    fit: list[float]
    uv: list[list[tuple[int, int] | None]]  # per individual, per camera: where it projected (None: not seen)
    position: list[float]
    velocity: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    last_t: float | None = None
    colour: ColourModel | None = None
    colour_learned_at: float = -math.inf
    colour_tried_at: float = -math.inf


class PaperLoopTracker:
    """The paper's tracker, per-individual loops; the interface of ``TrackerCore``."""

    def __init__(self, room: Room, cameras: dict[str, Camera], params: TrackerParams | None = None, seed: int | None = None):
        if not cameras:
            raise ValueError(f"room {room.id}: the loop tracker needs at least one camera")
        self.room = room
        self.p = p = params or room.tracker
        if p.neighbourhood_px % 2 == 0:
            raise ValueError(f"neighbourhood_px must be an odd number of pixels, got {p.neighbourhood_px}")
        self.ids = list(cameras)
        self.cams = [_Cam(cid, cameras[cid]) for cid in self.ids]
        self.lo = [float(v) for v in room.bounds.min]
        self.hi = [float(v) for v in room.bounds.max]
        self.rand = random.Random(p.seed if seed is None else seed)
        self.half = p.neighbourhood_px // 2
        self.area = float(p.neighbourhood_px ** 2)
        self.sigma = [float(s) for s in p.thermal_sigma_m]
        self.races: list[_Race] = []
        self.iteration = 0
        self._next_id = 1
        self._t_prev: float | None = None
        self.frames: list[MaskFrame | None] = [None] * len(self.ids)
        self.motion: list[np.ndarray | None] = [None] * len(self.ids)
        self.colour_masks: list[dict[int, np.ndarray]] = [{} for _ in self.ids]
        self._pixels: list[tuple[int, np.ndarray]] = []  # (camera, flat indices of its motion pixels)
        self._voting = 0  # cameras whose current mask counts

    # ------------------------------------------------------------------ step
    def step(self, t: float, frames: dict[str, MaskFrame | None]) -> TrackerOutput:
        """The latest masks of every camera at time t (None: no frame): iterations, then colour."""
        unknown = set(frames) - set(self.ids)
        if unknown:
            raise KeyError(f"masks from unknown camera(s) {', '.join(sorted(unknown))} (room {self.room.id} has {', '.join(self.ids)})")
        for c, cid in enumerate(self.ids):
            f = frames.get(cid)
            if f is not None and f.shape != (self.cams[c].height, self.cams[c].width):
                raise ValueError(f"camera {cid}: mask is {f.shape[1]}x{f.shape[0]}, calibration is {self.cams[c].width}x{self.cams[c].height}")
            self.frames[c] = f
            useful = f is not None and not f.settling and not f.lighting_change
            self.motion[c] = f.motion if useful else None
            self.colour_masks[c] = dict(f.colour) if useful else {}
        self._voting = sum(m is not None for m in self.motion)
        self._pixels = [(c, px) for c, m in enumerate(self.motion) if m is not None and (px := np.flatnonzero(m)).size]
        lost: list[Track] = []
        born: list[int] = []
        if self._voting:
            for _ in range(self.p.iterations_per_frame):
                dead, new = self.iterate(t)
                lost += dead
                born += new
            self._learn_colours(t)
        self._t_prev = t
        return TrackerOutput(t, self.iteration, self.tracks(t), lost, self.colour_models(), born)

    # ------------------------------------------------------------- fitness
    def _count(self, mask: np.ndarray, u: int, v: int) -> int:
        h = self.half
        return int(np.count_nonzero(mask[max(0, v - h):v + h + 1, max(0, u - h):u + h + 1]))

    def evaluate(self, x: float, y: float, z: float, race: int | None = None) -> tuple[float, list[tuple[int, int] | None]]:
        """Eq. 1 (explorers, ``race`` None) or eq. 4 (an individual of race ``race``): the sum
        over cameras divided by the number of cameras voting; and the pixel it projects to in
        each camera."""
        total = 0.0
        uvs: list[tuple[int, int] | None] = [None] * len(self.cams)
        for c, cam in enumerate(self.cams):
            mask = self.motion[c]
            if mask is None:
                continue
            pix = cam.project(x, y, z)
            if pix is None:
                continue
            uvs[c] = pix
            u, v = pix
            p = max(1, self._count(mask, u, v)) / self.area  # eq. 2
            if race is not None:
                col = self.colour_masks[c].get(race)
                if col is not None:
                    p = 0.5 * (p + max(1, self._count(col, u, v)) / self.area)  # eqs. 4, 5
            total += p
        return total / self._voting if self._voting else 0.0, uvs

    # ----------------------------------------------------------- operators
    def _uniform(self) -> list[float]:
        return [lo + self.rand.random() * (hi - lo) for lo, hi in zip(self.lo, self.hi)]

    def _abduct(self) -> list[float]:
        """A point uniform in depth along the ray of a random motion pixel (Fig. 2)."""
        c, px = self._pixels[self.rand.randrange(len(self._pixels))]
        cam = self.cams[c]
        k = int(px[self.rand.randrange(px.size)])
        u = k % cam.width + self.rand.random() - 0.5
        v = k // cam.width + self.rand.random() - 0.5
        d = cam.ray(u, v)
        o = cam.origin
        near, far = 0.0, math.inf
        for a in range(3):
            if abs(d[a]) < 1e-12:
                if not self.lo[a] <= o[a] <= self.hi[a]:
                    return self._uniform()
                continue
            t0, t1 = (self.lo[a] - o[a]) / d[a], (self.hi[a] - o[a]) / d[a]
            near, far = max(near, min(t0, t1)), min(far, max(t0, t1))
        if far <= near:
            return self._uniform()
        s = near + self.rand.random() * (far - near)
        return [o[0] + s * d[0], o[1] + s * d[1], o[2] + s * d[2]]

    def _clip(self, pt: list[float]) -> list[float]:
        return [min(max(v, lo), hi) for v, lo, hi in zip(pt, self.lo, self.hi)]

    def _nearest_race(self, pt: list[float], radius: float) -> _Race | None:
        best, best_d2 = None, radius * radius
        for race in self.races:
            dx, dy = pt[0] - race.position[0], pt[1] - race.position[1]
            d2 = dx * dx + dy * dy
            if d2 < best_d2:
                best, best_d2 = race, d2
        return best

    def _update_position(self, race: _Race, t: float) -> None:
        """Fitness-weighted mean of the race's individuals (paper III-B), and a smoothed velocity."""
        total = sum(race.fit)
        if total <= 0:
            return
        pos = [sum(f * ind[a] for f, ind in zip(race.fit, race.pop)) / total for a in range(3)]
        if race.last_t is not None and t > race.last_t:
            dt = t - race.last_t
            w = min(1.0, dt / 0.5)
            race.velocity = [(1 - w) * vel + w * (new - old) / dt for vel, new, old in zip(race.velocity, pos, race.position)]
        race.position, race.last_t = pos, t

    def iterate(self, t: float) -> tuple[list[Track], list[int]]:
        """One iteration of the algorithm on the current masks: (tracks of races that died, ids of races born)."""
        self.iteration += 1
        p = self.p
        # 1. the explorer race: abduction along motion rays + random mutation
        n_abd = int(round(p.explorers * p.abduction_fraction)) if self._pixels else 0
        explorers = []
        for i in range(p.explorers):
            pt = self._abduct() if i < n_abd else self._uniform()
            f, uv = self.evaluate(pt[0], pt[1], pt[2])
            explorers.append((pt, f, uv))
        # 2. every individual of every race; the race's position
        for race in self.races:
            for j, ind in enumerate(race.pop):
                race.fit[j], race.uv[j] = self.evaluate(ind[0], ind[1], ind[2], race.id)
            self._update_position(race, t)
        # 3. explorers near a race replace its worst individual when fitter
        for pt, f, uv in explorers:
            race = self._nearest_race(pt, p.cover_radius_m)
            if race is None:
                continue
            worst = min(range(len(race.fit)), key=race.fit.__getitem__)
            if f > race.fit[worst]:
                race.pop[worst], race.fit[worst], race.uv[worst] = list(pt), f, uv
        # 4. deaths: a race whose best individual is under the threshold has lost its person
        lost = [self._track(r, t) for r in self.races if max(r.fit) < p.death_threshold]
        self.races = [r for r in self.races if max(r.fit) >= p.death_threshold]
        self._merge()
        # 5. births: the fittest explorer over the threshold that no race covers
        born = []
        if len(self.races) < p.max_races:
            free = [(f, pt) for pt, f, _ in explorers if f >= p.birth_threshold and self._nearest_race(pt, p.cover_radius_m) is None]
            if free:
                _, seed = max(free, key=lambda e: e[0])
                born.append(self._found(seed, explorers, t).id)
        # 6. next generation: elitism + thermal noise
        for race in self.races:
            self._next_generation(race)
        return lost, born

    def _merge(self) -> None:
        """Two races closer than ``merge_radius_m`` (x-y) are one: the one with the lower mean
        fitness goes (the younger on a tie)."""
        r2 = self.p.merge_radius_m ** 2
        keep: list[_Race] = []
        for race in sorted(self.races, key=lambda r: (-sum(r.fit), r.id)):
            if all((race.position[0] - k.position[0]) ** 2 + (race.position[1] - k.position[1]) ** 2 >= r2 for k in keep):
                keep.append(race)
        self.races = sorted(keep, key=lambda r: r.id)

    def _found(self, seed: list[float], explorers: list, t: float) -> _Race:
        p = self.p
        r2 = p.cover_radius_m ** 2
        near = sorted(((f, pt, uv) for pt, f, uv in explorers if (pt[0] - seed[0]) ** 2 + (pt[1] - seed[1]) ** 2 < r2),
                      key=lambda e: -e[0])[:p.race_size]
        pop = [list(pt) for _, pt, _ in near]
        fit = [f for f, _, _ in near]
        uvs = [uv for _, _, uv in near]
        while len(pop) < p.race_size:
            parent = pop[self.rand.randrange(len(near))]
            pop.append(self._clip([v + self.rand.gauss(0.0, s) for v, s in zip(parent, self.sigma)]))
            fit.append(0.0)
            uvs.append([None] * len(self.cams))
        race = _Race(self._next_id, t, pop, fit, uvs, list(pop[0]))
        self._next_id += 1
        self._update_position(race, t)
        self.races.append(race)
        return race

    def _next_generation(self, race: _Race) -> None:
        p = self.p
        M = len(race.pop)
        n_elite = max(1, int(round(M * p.elite_fraction)))
        order = sorted(range(M), key=lambda j: -race.fit[j])[:n_elite]
        pop = [race.pop[j] for j in order]
        fit = [race.fit[j] for j in order]
        uvs = [race.uv[j] for j in order]
        for _ in range(M - n_elite):
            parent = pop[self.rand.randrange(n_elite)]
            pop.append(self._clip([v + self.rand.gauss(0.0, s) for v, s in zip(parent, self.sigma)]))
            fit.append(0.0)
            uvs.append([None] * len(self.cams))
        race.pop, race.fit, race.uv = pop, fit, uvs

    # --------------------------------------------------------------- colour
    def _learn_colours(self, t: float) -> None:
        """III-D, once per set of masks, with the histogram code of services.tracker.colour."""
        sizes = np.array([[c.width, c.height] for c in self.cams])
        for race in self.races:
            uv = np.array([[pix if pix is not None else (0, 0) for pix in ind] for ind in race.uv], np.int64)  # (M, C, 2)
            uv = uv.transpose(1, 0, 2)
            seen = np.array([[pix is not None for pix in ind] for ind in race.uv]).T  # (C, M)
            fit = np.array(race.fit)
            if race.colour is None:
                if t - race.colour_tried_at < 0.5:
                    continue
                race.colour_tried_at = t
                boxes = colour.learn(colour.cell_histogram(self.frames, uv, seen), self.p.colour_bin_fraction)
            elif t - race.colour_learned_at >= self.p.colour_relearn_s:
                boxes = colour.learn(colour.race_histogram(self.frames, race.id), self.p.colour_bin_fraction)
            else:
                boxes = None
            if boxes:
                race.colour = ColourModel(race.id, boxes)
                race.colour_learned_at = t
            if race.colour is not None:
                rois = colour.roi(uv, seen, fit, sizes)
                race.colour.roi = {cid: r for cid, r in zip(self.ids, rois) if r is not None}

    # --------------------------------------------------------------- output
    def _track(self, race: _Race, t: float) -> Track:
        best = max(range(len(race.fit)), key=race.fit.__getitem__)
        x, y, z = race.position
        vx, vy, vz = race.velocity
        cams = [cid for cid, pix in zip(self.ids, race.uv[best]) if pix is not None]
        return Track(race.id, x, y, z, vx, vy, vz, race.fit[best],
                     hsv.display_colour(race.colour.boxes) if race.colour else "#808080", t - race.born, cams)

    def tracks(self, t: float | None = None) -> list[Track]:
        t = self._t_prev if t is None else t
        return [self._track(r, t or 0.0) for r in self.races]

    def colour_models(self) -> list[ColourModel]:
        return [r.colour for r in self.races if r.colour is not None]


# ------------------------------------------------------------------ speed
def speed(people: int, cameras: int = 4, iterations: int = 20, settle_steps: int = 45) -> dict:
    """Iterations per second of the loop tracker, measured as ``bench/bench_tracker.py speed``
    measures ours: the same synthetic 320x240 masks (upright cylinders in a 5 x 4 m room),
    races born and settled over ``settle_steps`` steps, then ``iterations`` iterations timed."""
    from bench.bench_tracker import PEOPLE, masks, rig, room, settle_and_time

    if not 1 <= people <= len(PEOPLE):
        raise ValueError(f"people must be 1-{len(PEOPLE)} (the people bench/bench_tracker.py places), got {people}")
    if cameras < 1 or iterations < 1:
        raise ValueError(f"cameras and iterations must be positive, got {cameras} and {iterations}")
    cams = rig(cameras)
    frames = masks(PEOPLE[:people], cams)
    tracker = PaperLoopTracker(room(cams), cams, TrackerParams(seed=1))
    it_s, _ = settle_and_time(tracker.step, tracker.iterate, frames, iterations, settle_steps)
    return {"people": people, "cameras": cameras, "races": len(tracker.races), "iterations_per_s": round(it_s, 1)}


def compare_speed(people: int, cameras: int = 4, iterations_loop: int = 20, iterations_ours: int = 1000) -> dict:
    """The loop tracker and ours (``bench_tracker.speed``) on the same masks: both rates and the speed-up."""
    from bench.bench_tracker import speed as ours_speed

    loop = speed(people, cameras, iterations_loop)
    ours = ours_speed(people, cameras, iterations_ours)
    return {"people": people, "cameras": cameras, "races_loop": loop["races"], "races_ours": ours["races"],
            "loop_iterations_per_s": loop["iterations_per_s"], "ours_iterations_per_s": ours["iterations_per_s"],
            "speedup": round(ours["iterations_per_s"] / loop["iterations_per_s"], 1)}
