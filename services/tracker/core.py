"""The evolutive multimodal 3D tracker (paper section III): masks of all cameras -> tracks.

One iteration:
1. the explorer race is generated anew (random mutation + abduction) and, with every tracking
   race, evaluated in one batch over all cameras;
2. each race's position is the fitness-weighted mean of its individuals;
3. explorers near a race replace its worst individuals when fitter; fit explorers not covered
   by any race found a new race;
4. races whose best fitness stays under the death threshold die; races that stay on top of each
   other merge;
5. the next generation of each race: elitism + thermal noise.

The core does no I/O and reads no clock: ``step(t, frames)`` gets the scene time and the latest
mask frame of each camera (None: that camera is offline) and returns tracks and colour models.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..common import colour as hsv
from ..common.camera import Camera
from ..common.config import Room, TrackerParams
from ..common.schema import ColourModel, MaskFrame, Track
from . import colour
from .explorers import Explorers
from .fitness import CameraRig, FitnessModel, Scores, combine
from .races import RaceInfo, Races


# centre probe (see TrackerCore._probe_centres): a 0.8 m square grid of 5 cm, at 70 % and 85 %
# of the person's height (chest and shoulders: a sitter's legs reach forward); a point is inside the person where the motion fitness saturates
CENTRE_PROBE_HALF_M = 0.4
CENTRE_PROBE_STEP_M = 0.05
CENTRE_PROBE_LEVELS = (0.7, 0.85)
CENTRE_PROBE_SATURATION = 0.9
CENTRE_PROBE_MIN_POINTS = 6
# a region smaller than this per level (m^2; half the chest section of a slim adult) was cut by a
# view that sees only part of the person (furniture or someone else in front): that view is left out
CENTRE_PROBE_MIN_AREA_M2 = 0.025
TOP_GAP_M = 0.1  # the longest unsupported stretch of the top probe's column that is bridged (the neck)
CENTRE_PROBE_SPEED = 0.3  # m/s: faster races are walking people, left to the race mean
# stoop probe (see TrackerCore._probe_centres): the section of an upright person's hull this far
# under its top is their head (a few hundred cm^2); of someone bending down, their back: a person
# whose top is over STOOP_MIN_TOP_M with a section of STOOP_MIN_AREA_M2 or more there is stooping
STOOP_PROBE_DEPTH_M = 0.18
STOOP_MIN_AREA_M2 = 0.07
STOOP_MIN_TOP_M = 1.0
# lying probe (see TrackerCore._probe_lying): races whose top is under LYING_PROBE_MAX_TOP_M (on
# the floor, a bed or a sofa) are probed on a grid of +-LYING_PROBE_HALF_M at these depths under their top
LYING_PROBE_MAX_TOP_M = 1.0
LYING_PROBE_HALF_M = 1.3
WALKED_FRAMES = 8  # a race that walked upright this many frames is a person (capture heals no ghost under it)
LYING_PROBE_DEPTHS = (0.08, 0.16, 0.24, 0.32, 0.4)
LYING_PROBE_MIN_Z_M = 0.04
LYING_PROBE_SPEED = 1.0  # m/s: races faster than this are falling (or getting up), left to the race mean
LYING_PROBE_MIN_AREA_M2 = 0.1  # a body's cells per level under this (m^2): a view is cut, leave it out
LYING_MIN_LENGTH_M = 1.0  # a body this long at least ...
LYING_MIN_ASPECT = 2.5  # ... and this many times as long as wide
STATURE_MIN_SAMPLES = 30  # the lying probe trusts a stature learned over this many frames of walking (2 s at 15 fps)
LYING_DEFAULT_STATURE_M = 1.6  # an adult, until the person's stature is known
LYING_LENGTH_OF_STATURE = 0.92  # the hull of a body lying down is this fraction of the person's stature long (feet, head)
LYING_STOOD_FRACTION = 0.85  # a race whose top is this fraction of the stature is standing (a fall has not begun)
LYING_HEAD_KEEP_M = 0.4  # the head end stays where it was when an end of the body is this close to it
LYING_HEAD_SHORT_M = 0.2  # ... and is kept when the cells end this much short of it (the head's end missed), not moved in
LYING_FEET_MARGIN_M = 0.5  # the feet are at the end nearer where the person stood, when nearer by this much ...
LYING_TOPPLE_S = 2.5  # ... if the body is found this soon after they stood (a fall; lying down on a bed takes longer)
LYING_FEET_NEAR_M = 0.6  # ... and this near (feet stay put in a fall; someone who tripped while walking last stood elsewhere)
LYING_SAT_S = 1.0  # someone whose top stayed between 1 m and LYING_STOOD_FRACTION of their stature this long sat up ...
LYING_RECLINE_S = 3.0  # ... and a body found this soon after: they lay back, and the head is at the end their upper body went to ...
LYING_UPPER_MARGIN_M = 0.1  # ... where it last was (over 1 m) at least this far from the middle of the body
LYING_PEAK_BIN_M = 0.1  # bins of the profile along the body
LYING_GUESS_FLIP = 15  # frames the profile must disagree with its earlier choice before it changes its mind
LYING_RIVAL_ABOVE_M = 0.25  # a race whose top is this much higher is someone else beside the body ...
LYING_RIVAL_RADIUS_M = 0.3  # ... whose feet and legs take the cells this close to them
LYING_SAME_BODY_M = 0.25  # two lying races whose torso points are this close have found one body: they merge at once ...
LYING_SAME_BOX = 0.7  # ... as do two whose body boxes overlap by this share of the smaller one
LYING_BODY_MARGIN_M = 0.15  # the body's box reaches this far beyond its cells
LYING_HOLD_S = 1.0  # a body the probe misses is held where it was found for this long (the race still, low) ...
LYING_HOLD_RISE_M = 0.1  # ... unless its top has risen this much since (getting up)


def _lying_body(xy: np.ndarray, w: np.ndarray, step: float, torso_fraction: float, min_length: float = 0.0,
                head_near: np.ndarray | None = None, feet_near: np.ndarray | None = None,
                guess_near: np.ndarray | None = None, flip: bool = False, upper_near: np.ndarray | None = None) -> tuple | None:
    """The torso x-y, the box and the head end (x-y; None when only the profile told it, which
    is not kept from frame to frame) of a body lying down from the cells ``xy``
    (n, 2) of its hull, each weighted by the levels it fills (n,); None when the cells are not a
    long body.  The torso is placed as on a body at least ``min_length`` long (the person's
    stature, when known: the cells of one end may be hidden or taken by someone beside them).

    Which end is the head: the end within ``LYING_HEAD_KEEP_M`` of ``head_near`` (where it was
    last frame: the body has not moved), or nearer it by ``LYING_FEET_MARGIN_M`` with ``head_near``
    on the body's axis (the cells of the head's end are missed this frame: ``head_near`` is kept); else the end further from ``feet_near`` (where the
    person last stood: a fall topples about the feet) when the other is within
    ``LYING_FEET_NEAR_M`` of it and the two differ by ``LYING_FEET_MARGIN_M``; else the end on the side of
    ``upper_near`` (where the upper body of someone who sat up last was, over 1 m: they lay back) when
    it is ``LYING_UPPER_MARGIN_M`` off the middle; else the end nearer the peak of the profile along the body (its
    bulk, chest and hips, is nearer the head than the feet; a hull from two views is too coarse
    for that, hence the other two first).  The profile's choice holds to ``guess_near`` (its
    choice last frame) unless ``flip`` (it has disagreed for a while): a frame's profile is noisy;
    and, as a known head end, it is kept where the cells end well short of it.

    Returns (torso, box, head end or None, the profile's guess or None, whether this frame's
    profile disagreed with ``guess_near``)."""
    m = (w[:, None] * xy).sum(axis=0) / w.sum()
    d = xy - m
    cov = (w[:, None, None] * d[:, :, None] * d[:, None, :]).sum(axis=0) / w.sum()
    axis = np.linalg.eigh(cov)[1][:, 1]  # eigenvalues ascending: the long axis is the last
    across = np.array([-axis[1], axis[0]])
    a, b = d @ axis, d @ across
    lo, hi = np.percentile(a, [1, 99])
    length, width = hi - lo + step, float(np.subtract(*np.percentile(b, [99, 1]))) + step
    if length < LYING_MIN_LENGTH_M or length < LYING_MIN_ASPECT * width:
        return None
    ends = np.stack([m + (lo - step / 2) * axis, m + (hi + step / 2) * axis])
    sign = 0.0  # +1: the head is at the hi end
    kept = None

    def _end_of(point: np.ndarray) -> float:
        # +1 / -1: the body's end where point is, or whose cells were missed this frame (the end nearer it, with
        # point still on the axis); 0: neither (the body moved)
        d = np.linalg.norm(ends - point, axis=1)
        on_axis = abs(float((point - m) @ across)) < LYING_HEAD_KEEP_M
        if d.min() < LYING_HEAD_KEEP_M or (d.max() - d.min() >= LYING_FEET_MARGIN_M and on_axis):
            return 1.0 if d[1] < d[0] else -1.0
        return 0.0

    def _short_of(point: np.ndarray, sign: float) -> bool:  # the cells end LYING_HEAD_SHORT_M short of point, on the sign's end
        return sign * float((point - ends[1 if sign > 0 else 0]) @ axis) > LYING_HEAD_SHORT_M

    if head_near is not None:
        sign = _end_of(head_near)
        if sign:
            # cells that end well short of it missed the head's end this frame: the head stays (taking such
            # an end for the head, it crept toward the feet and stayed there: day-in-the-flat's bed, 28 cm)
            kept = head_near if _short_of(head_near, sign) else None
    if not sign and feet_near is not None:
        d = np.linalg.norm(ends - feet_near, axis=1)
        if abs(d[0] - d[1]) > LYING_FEET_MARGIN_M and d.min() < LYING_FEET_NEAR_M:
            sign = 1.0 if d[0] < d[1] else -1.0
    middle = 0.5 * (lo + hi)
    if not sign and upper_near is not None:
        off = float((upper_near - m) @ axis) - middle
        if abs(off) >= LYING_UPPER_MARGIN_M:
            sign = 1.0 if off > 0 else -1.0
    known, disagrees = bool(sign), False
    if not sign:
        edges = np.arange(lo, hi + LYING_PEAK_BIN_M, LYING_PEAK_BIN_M)
        profile = np.convolve(np.histogram(a, edges, weights=w)[0], [1.0, 2.0, 1.0], mode="same")
        peak = 0.5 * (edges[:-1] + edges[1:])[profile.argmax()]
        sign = 1.0 if hi - peak < peak - lo else -1.0
        held = 0.0 if guess_near is None else _end_of(guess_near)
        if held:
            disagrees = held != sign
            sign = sign if flip else held
            # the profile's head end is kept as a known one is (day-in-the-flat's evening bed: the cells
            # reached her head on the pillow in one frame as she lay back, then ended 0.5 m short, 28 cm)
            kept = guess_near if sign == held and _short_of(guess_near, sign) else None
    if kept is not None:  # the cells of the head's end are missed, but where the head is is known: the body reaches it
        k = float((kept - m) @ axis)
        lo, hi = (lo, max(hi, k - step / 2)) if sign > 0 else (min(lo, k + step / 2), hi)
        length, middle = hi - lo + step, 0.5 * (lo + hi)
    # from the head end, and from the feet, as on a body of the person's length: the mean of the two
    # halves the error when the cells of one end are missing (hidden, or not different from the floor)
    torso = m + (middle + sign * (0.5 - torso_fraction) * max(length, min_length)) * axis
    margin = step / 2 + LYING_BODY_MARGIN_M
    reach = xy if kept is None else np.vstack([xy, kept])
    end = ends[1 if sign > 0 else 0]
    head = end if kept is None else kept
    return torso, np.concatenate([reach.min(axis=0) - margin, reach.max(axis=0) + margin]), head if known else None, None if known else head, disagrees


@dataclass
class TrackerOutput:
    t: float
    iteration: int
    tracks: list[Track]
    lost: list[Track]  # confirmed tracks that died in this step, with their last state
    models: list[ColourModel]
    born: list[int] = field(default_factory=list)


class TrackerCore:
    def __init__(self, room: Room, cameras: dict[str, Camera], params: TrackerParams | None = None, seed: int | None = None):
        self.room = room
        self.p = params or room.tracker
        p = self.p
        self.rig = CameraRig(cameras)
        self.lo = np.array(room.bounds.min, float)
        self.hi = np.array(room.bounds.max, float)
        self.fitness = FitnessModel(self.rig, p.neighbourhood_px, p.drop_worst_camera)
        self.explorers = Explorers(self.rig.cameras, self.lo, self.hi, p.explorers, p.abduction_fraction)
        self.races = Races(p.race_size, self.lo, self.hi)
        self.rng = np.random.default_rng(p.seed if seed is None else seed)
        self.sigma = np.array(p.thermal_sigma_m, float)
        self.floor = 1.0 / (p.neighbourhood_px ** 2)  # the minimum probability of eqs. 2 and 5
        self.iteration = 0
        self.frames: list[MaskFrame | None] = [None] * len(self.rig.ids)
        self._close_since: dict[tuple[int, int], float] = {}
        self._hold = False
        self._t_prev: float | None = None
        self._last_scores: tuple[Scores, int] | None = None
        self._dt_step = 0.0
        self._views = np.zeros(0, int)
        self._claims_now = None
        self._claims_cache = None

    # ------------------------------------------------------------------ step
    def step(self, t: float, frames: dict[str, MaskFrame | None]) -> TrackerOutput:
        """Feed the latest masks of every camera at time t and run the configured iterations."""
        unknown = set(frames) - set(self.rig.ids)
        if unknown:
            raise KeyError(f"masks from unknown camera(s) {', '.join(sorted(unknown))} (room {self.room.id} has {', '.join(self.rig.ids)})")
        self.frames = [frames.get(cid) for cid in self.rig.ids]
        for c, f in enumerate(self.frames):
            if f is not None and f.shape != (self.rig.size[c, 1], self.rig.size[c, 0]):
                raise ValueError(f"camera {self.rig.ids[c]}: mask is {f.shape[1]}x{f.shape[0]}, calibration is {self.rig.size[c, 0]}x{self.rig.size[c, 1]}")
        # a global lighting change, or a camera (re)learning its background, makes masks unreliable
        # for a moment: nobody dies then; a settling camera's empty mask means nothing: it does not vote
        self._hold = any(f is not None and (f.lighting_change or f.settling) for f in self.frames)
        self.frames = [None if f is not None and f.settling else f for f in self.frames]
        motion = [f.motion if f is not None else None for f in self.frames]
        races_with_colour = {r.id for r in self.races.info if r.colour is not None}
        colour_masks = {rid: [f.colour.get(rid) if f is not None else None for f in self.frames] for rid in races_with_colour}
        self.fitness.set_masks(motion, {k: v for k, v in colour_masks.items() if any(m is not None for m in v)})
        self.explorers.set_motion(motion, self.rng, pool=max(256, 2 * self.p.explorers))
        lost: list[Track] = []
        born: list[int] = []
        self._claims_now = self._claims()  # image boxes of the people tracked: once per set of masks
        for _ in range(self.p.iterations_per_frame):
            l, b = self._iterate(t)
            lost += l
            born += b
        lost += self._merge(t)
        self._dt_step = 0.0 if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        self._per_step(t)
        return TrackerOutput(t, self.iteration, self.tracks(), lost, self.colour_models(), born)

    def _iterate(self, t: float) -> tuple[list[Track], list[int]]:
        self.iteration += 1
        p = self.p
        races = self.races
        explorers = self.explorers.generate(self.rng)
        E, R, M = len(explorers), len(races), races.size
        points = np.concatenate([explorers, races.pop.reshape(-1, 3)])
        scores = self.fitness.evaluate(points, races.individual_ids(), colour_from=E)
        explorer_fit = self.fitness.explorer_fitness(scores, slice(0, E))
        hot = np.flatnonzero(explorer_fit >= p.birth_threshold)  # explorers fit enough to found a race
        claims = None
        if R:
            support = self.fitness.race_support(scores, slice(E, None))  # (C, R*M)
            races.fit = combine(support, scores.seen[:, E:], self.fitness.drop_worst).reshape(R, M)
            best = races.fit.argmax(axis=1)
            # 3D evidence: the best individual must be supported in at least two views whose
            # motion is not explained by a better race (the ghost where two people's rays cross)
            supported = support.reshape(-1, R, M)[:, np.arange(R), best] >= p.view_support  # (C, R)
            claims = self._current_claims()
            if claims is not None and len(claims[1]) > 0 and R > 1:
                boxes, owners = claims
                uv = scores.uv(E + np.arange(R) * M + best)[:, :, None, :]  # (C, R, 1, 2)
                inside = (uv >= boxes[:, None, :, :2]).all(axis=-1) & (uv <= boxes[:, None, :, 2:]).all(axis=-1)  # (C, R, R')
                q = np.array([r.quality for r in races.info])
                # only a race elsewhere explains another's motion: people side by side overlap in the images
                g = races.position[:, None, :2] - races.position[owners][None, :, :2]
                better = (q[owners][None, :] > q[:, None] + 0.05) & ((g * g).sum(axis=2) > p.cover_radius_m ** 2)  # (R, R')
                supported &= ~(inside & better[None]).any(axis=2)
            self._views = supported.sum(axis=0)
            C = len(self.rig.ids)
            motion = combine(scores.p_mov[:, E:].reshape(C, R, M).max(axis=2), scores.seen[:, E:].reshape(C, R, M).any(axis=2), False)
            # motion found by explorers close by also counts: the person set off again
            moving = explorers[hot, :2]
            if len(moving):
                d = moving[None] - races.position[:, None, :2]
                motion = np.where(((d * d).sum(axis=2) < p.cover_radius_m ** 2).any(axis=1), 1.0, motion)
            for info, m, pos in zip(races.info, motion, races.position):
                if m >= p.still_motion:
                    info.anchor = None
                elif info.anchor is None:
                    info.anchor = pos[:2].copy()
            races.confine(p.race_radius_m, p.still_radius_m)
            races.update_positions(t, self.floor, p.weight_power)
            self._timers(t)
            races.inject(explorers, explorer_fit, p.cover_radius_m)
            self._last_scores = (scores, E)
        claims = claims if R else None
        lost = self._deaths(t)
        born = self._births(t, explorers, explorer_fit, scores, claims, hot)
        drift = None
        if len(races) and self._t_prev is not None and t > self._t_prev:
            dt = (t - self._t_prev) / max(1, p.iterations_per_frame)
            drift = races.velocity * dt
        races.next_generation(self.rng, p.elite_fraction, self.sigma, self.floor, drift)
        return lost, born

    # ------------------------------------------------------------ operators
    def _timers(self, t: float) -> None:
        """Death and confirmation timers from each race's best fitness."""
        p = self.p
        best = self.races.fit.max(axis=1)
        views = self._views if len(self._views) == len(best) else np.full(len(best), 99)
        need = min(p.min_views, int(self.fitness.active.sum()))
        for b, v, info in zip(best, views, self.races.info):
            info.quality = float(b) if info.quality < 0 else 0.9 * info.quality + 0.1 * float(b)
            if b < p.death_threshold or v < need:
                if not self._hold:
                    info.low_since = t if info.low_since is None else info.low_since
                info.unseen_since = t if info.unseen_since is None else info.unseen_since
                info.good_since = None
            else:
                info.low_since = info.unseen_since = None
                info.good_since = t if info.good_since is None else info.good_since
                if not info.confirmed and t - info.good_since >= p.confirm_s:
                    info.confirmed = True

    def _per_step(self, t: float) -> None:
        """Once per set of masks: cameras used, colour learning and ROIs of each race."""
        races = self.races
        if not len(races) or self._last_scores is None:
            return
        scores, E = self._last_scores
        C, M = len(self.rig.ids), races.size
        R = min(len(races), (scores.seen.shape[1] - E) // M)
        seen = scores.seen[:, E:E + R * M].reshape(C, R, M)
        pts = races.pop[:R].reshape(-1, 3)
        # ROIs and cells are read by capture in the real (distorted) image
        uv = np.stack([np.rint(self.rig.project_image(c, pts)) for c in range(C)]).astype(np.int64).reshape(C, R, M, 2)
        tops = self._probe_tops()
        # the probe's levels are fractions of the person's height: the smoothed top (probed through
        # the person's middle) rather than this column's, which misses the narrow head when the race is off-centre
        heights = np.array([tops[r] if info.top is None else info.top for r, info in enumerate(races.info)])
        speed = np.linalg.norm(races.velocity[:, :2], axis=1)
        centres, stooped = self._probe_centres(heights, speed) if self.p.centre_probe else (np.full((len(races), 2), np.nan), np.zeros(len(races), bool))
        bodies = self._probe_lying(t, heights, speed) if self.p.centre_probe else {}
        held = set()
        for r, info in enumerate(races.info[:R]):
            # a body missed for a moment (a view's hull left out, a hole) is still there: the race has not moved off
            # and the person is not getting up (the top no higher than when the body was found)
            if (r not in bodies and info.body is not None and info.body_seen is not None and t - info.body_seen[0] <= LYING_HOLD_S
                    and speed[r] < LYING_PROBE_SPEED and heights[r] < min(LYING_PROBE_MAX_TOP_M, info.body_seen[2] + LYING_HOLD_RISE_M)):
                bodies[r] = (info.body_seen[1], info.body, info.head, info.guess, False, info.body_z)
                held.add(r)
        for r, body in bodies.items():
            centres[r] = body[0]
        found = ~np.isnan(centres).any(axis=1)
        if found.any():  # the head is narrow: probe the top again through the middle of the person (the higher of the two columns)
            tops = np.where(found, np.maximum(tops, self._probe_tops(np.where(found[:, None], centres, races.position[:, :2]))), tops)
        people = self._person_boxes()
        crowded = colour.overlapping(people)  # (C, R): views where another race's person overlaps
        for r, info in enumerate(races.info[:R]):
            a = 1.0 if info.top is None or self._dt_step <= 0 else min(1.0, self._dt_step / max(self.p.top_smoothing_s, 1e-6))
            info.top = float(tops[r]) if info.top is None else (1 - a) * info.top + a * float(tops[r])
            # walking upright: the top is their stature (not sitting down or lying on a sofa, the race
            # moving as fast along the body; a top well under the stature learned so far is not a walk)
            upright = info.top >= max(STOOP_MIN_TOP_M, LYING_STOOD_FRACTION * (info.stature or 0.0)) and r not in bodies
            if speed[r] >= CENTRE_PROBE_SPEED and upright:
                info.stature = info.top if info.stature is None else 0.95 * info.stature + 0.05 * info.top
                info.stature_samples += 1
                info.walked = info.walked or info.stature_samples >= WALKED_FRAMES
            info.centre = None if np.isnan(centres[r]).any() else centres[r]
            info.stooped = bool(stooped[r])
            info.body = bodies[r][1] if r in bodies else None
            if r not in bodies:
                info.body_z = None
            else:  # smoothed as the top
                info.body_z = bodies[r][5] if info.body_z is None else (1 - a) * info.body_z + a * bodies[r][5]
            if r in bodies and r not in held:  # kept while the body is missed for a frame
                info.body_seen = (t, bodies[r][0], float(heights[r]))
                info.head, guess, disagrees = bodies[r][2:5]
                info.guess_against = 0 if guess is None or not disagrees or info.guess_against >= LYING_GUESS_FLIP else info.guess_against + 1
                info.guess = guess
            standing = info.top >= LYING_STOOD_FRACTION * (info.stature or LYING_DEFAULT_STATURE_M)
            if standing and speed[r] < CENTRE_PROBE_SPEED:
                # standing (not walking, not toppling): where the feet will be if they fall
                info.stood = (races.position[r, :2] if info.centre is None else info.centre).copy()
                info.stood_t = t
                info.head = info.guess = None
            if standing:
                info.sat, info.sat_since = None, None
            elif info.top >= STOOP_MIN_TOP_M and r not in bodies:  # sitting up (or lying back: the upper body over 1 m)
                info.sat_since = t if info.sat_since is None else info.sat_since
                info.sat, info.sat_t = races.position[r, :2].copy(), t
            info.cameras = [cid for c, cid in enumerate(self.rig.ids) if self.fitness.active[c] and seen[c, r].mean() > 0.5]
            self._learn_colour(t, info, uv[:, r], seen[:, r], races.fit[r], ~crowded[:, r])
            info.person = {cid: people[c][r] for c, cid in enumerate(self.rig.ids) if people[c][r] is not None}

    def _probe_centres(self, tops: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R, 2) x-y centre of each upright, slow race's person (``speed``: the races' x-y speeds; nan where not probed), and (R,)
        whether they stoop (their hull's section STOOP_PROBE_DEPTH_M under the top is a back, not a head).

        Inside a person's visual hull the motion fitness saturates (every 5 x 5 box is full), so
        nothing pulls a race to the middle of its person: one that lagged behind someone who
        stopped stays off-centre by up to the hull's half-width.  The centre of the saturated
        part of a horizontal grid round the race, at chest and shoulder height, is the hull's
        middle.  Motion only (colour masks also hold arms and the floor near feet); grid points
        nearer another race are not this race's; people lying down (long hulls) and walking
        (frame differencing trails them) are left to the race mean.
        """
        races, p = self.races, self.p
        R = len(races)
        out, stooped = np.full((R, 2), np.nan), np.zeros(R, bool)
        probe = np.flatnonzero((tops >= p.lying_top_m) & (speed < CENTRE_PROBE_SPEED))
        if not len(probe) or self.fitness.active.sum() < 2:
            return out, stooped
        g = np.arange(-CENTRE_PROBE_HALF_M, CENTRE_PROBE_HALF_M + 1e-9, CENTRE_PROBE_STEP_M)
        gx, gy = np.meshgrid(g, g)
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        G, L = len(grid), len(CENTRE_PROBE_LEVELS)
        pts = np.empty((len(probe), L, G, 3))
        pts[..., :2] = races.position[probe, None, None, :2] + grid[None, None]
        pts[..., 2] = (np.asarray(CENTRE_PROBE_LEVELS)[None, :] * tops[probe, None])[:, :, None]
        P = len(probe)
        rivals = np.ones((P, R), bool)  # a grid point nearer another race belongs to that one
        rivals[np.arange(P), probe] = False
        ok, n, use = self._saturated(pts.reshape(P, L * G, 3), probe, rivals, L * CENTRE_PROBE_MIN_AREA_M2 / CENTRE_PROBE_STEP_M ** 2)
        xy = pts[..., :2].reshape(P, L * G, 2)
        # the views left may not close the region (two of them look along one direction): when it
        # reaches the grid's edge its centre is the grid's, not the person's; the race mean stays
        edge = np.tile((np.abs(grid) > CENTRE_PROBE_HALF_M - CENTRE_PROBE_STEP_M / 2).any(axis=1), L)
        open_ = (use > 0) & (ok & edge[None]).any(axis=1)
        centre = (xy * ok[..., None]).sum(axis=1) / np.maximum(n, 1)[:, None]
        out[probe] = np.where(((n >= CENTRE_PROBE_MIN_POINTS) & ~open_)[:, None], centre, np.nan)
        tall = np.flatnonzero(tops[probe] >= STOOP_MIN_TOP_M)
        if len(tall):  # the section just under the top: a head, or the back of someone bending down
            slab = pts[tall, 0].copy()
            slab[..., 2] = (tops[probe[tall]] - STOOP_PROBE_DEPTH_M)[:, None]
            _, n, _ = self._saturated(slab, probe[tall], rivals[tall], 0)  # every view: a head cut by one is no back
            stooped[probe[tall]] = n * CENTRE_PROBE_STEP_M ** 2 >= STOOP_MIN_AREA_M2
        return out, stooped

    def _saturated(self, pts: np.ndarray, probe: np.ndarray, rivals: np.ndarray, min_points: float,
                   rival_radius: float | None = None, two_hidden: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Which probe points ``pts`` (P, N, 3) of the races ``probe`` (P,) lie inside their person's
        visual hull: the motion fitness saturates in every camera that sees the point (two at least).

        A point nearer one of the race's ``rivals`` (P, R) than to the race (or, with
        ``rival_radius``, within that distance of a rival) is not its person's.
        Furniture (or someone else) hiding part of the person in one view cuts the region to the
        side that view still sees: when it holds fewer than ``min_points``, the view whose
        omission leaves the largest region is left out (with four cameras or more, as the races
        leave out their worst); with ``two_hidden``, when that is still too small, the pair of
        views whose omission leaves the largest region (a body on the floor behind a sofa is
        hidden from the two cameras on the sofa's side).  Returns ok (P, N), its count (P,) and
        the views left out (P,): 0 none, c + 1 camera c, over C a pair.
        """
        P, N = pts.shape[:2]
        s = self.fitness.evaluate(pts.reshape(-1, 3))
        # saturated in every camera that sees the point (row 0) and with each camera left out (rows 1..C)
        mov = np.where(s.seen, s.p_mov, 0.0)
        total, views = mov.sum(axis=0), s.seen.sum(axis=0)
        totals = np.concatenate([total[None], total[None] - mov])  # (1 + C, N)
        counts = np.concatenate([views[None], views[None] - s.seen])
        C = len(mov)
        pairs = np.array([(a, b) for a in range(C) for b in range(a + 1, C)] if two_hidden and C >= 4 else np.zeros((0, 2)), int)
        if len(pairs):  # ... and with each pair left out (rows 1 + C ...)
            totals = np.concatenate([totals, total[None] - mov[pairs[:, 0]] - mov[pairs[:, 1]]])
            counts = np.concatenate([counts, views[None] - s.seen[pairs[:, 0]] - s.seen[pairs[:, 1]]])
        ok = ((totals >= CENTRE_PROBE_SATURATION * counts) & (counts >= 2)).reshape(-1, P, N)
        if rivals.any():
            pos = self.races.position[:, :2]
            d = ((pts[:, :, None, :2] - pos[None, None]) ** 2).sum(axis=-1)  # (P, N, R)
            nearest = np.where(rivals[:, None, :], d, np.inf).min(axis=2)
            if rival_radius is None:
                ok &= (((pts[..., :2] - pos[probe, None]) ** 2).sum(axis=-1) <= nearest)[None]
            else:
                ok &= (nearest > rival_radius ** 2)[None]
        n = ok.sum(axis=2)  # (1 + C, P)
        use = np.zeros(P, int)
        if self.fitness.drop_worst and self.fitness.active.sum() >= 4:
            one = 1 + n[1:1 + C].argmax(axis=0)
            use = np.where(n[0] < min_points, one, 0)
            if len(pairs) and self.fitness.active.sum() >= 4:
                two = 1 + C + n[1 + C:].argmax(axis=0)
                use = np.where((use > 0) & (n[one, np.arange(P)] < min_points), two, use)
        return ok[use, np.arange(P)], n[use, np.arange(P)], use

    def _probe_lying(self, t: float, tops: np.ndarray, speed: np.ndarray) -> dict[int, tuple]:
        """{race index: what ``_lying_body`` found (torso x-y, body box x0, y0, x1, y1, head end,
        the profile's guess, whether the profile disagreed) and the mean height of the probe points
        inside the body's hull} for each low race whose person lies down.

        The hull of someone lying (on the floor, a bed, a sofa) is a long body in the top
        30 cm of its height; the race's mean sits anywhere along it (the middle of the hull, or
        the legs of a second race).  A 2.6 m grid round the race at three depths under its top
        gives the body's cells; its long axis is the principal axis of those cells, weighted by
        the levels each fills.  The bulk of a body (chest, shoulders, hips) is nearer the head
        than the feet: the head end is the end nearer the peak of the profile along the axis,
        and the torso centre sits ``lying_torso_fraction`` of the length from it.  Upright and
        sitting people (a short hull in their top 30 cm) are left to the centre probe.
        """
        races, p = self.races, self.p
        # not only slow ones: a race drifts along a lying body; but not while falling (the hull is not yet a body)
        probe = np.flatnonzero((tops < LYING_PROBE_MAX_TOP_M) & (speed < LYING_PROBE_SPEED))
        if not len(probe) or self.fitness.active.sum() < 2:
            return {}
        step = CENTRE_PROBE_STEP_M
        g = np.arange(-LYING_PROBE_HALF_M, LYING_PROBE_HALF_M + 1e-9, step)
        gx, gy = np.meshgrid(g, g)
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        edge = (np.abs(grid) > LYING_PROBE_HALF_M - step / 2).any(axis=1)
        depths = np.asarray(LYING_PROBE_DEPTHS)
        G, L = len(grid), len(depths)
        # someone upright or crouching beside the body is not part of it (a second race on the body has its top)
        rivals = tops[None, :] >= tops[probe, None] + LYING_RIVAL_ABOVE_M  # (P, R)
        centre = races.position[probe, :2].copy()
        out: dict[int, tuple] = {}
        todo = np.arange(len(probe))
        for _ in range(2):  # a body reaching the grid's edge: once more, round its cells
            P = len(todo)
            pts = np.empty((P, L, G, 3))
            pts[..., :2] = centre[todo, None, None] + grid[None, None]
            pts[..., 2] = np.maximum(tops[probe[todo], None] - depths[None], LYING_PROBE_MIN_Z_M)[:, :, None]
            ok, _, _ = self._saturated(pts.reshape(P, L * G, 3), probe[todo], rivals[todo], L * LYING_PROBE_MIN_AREA_M2 / step ** 2,
                                       LYING_RIVAL_RADIUS_M, two_hidden=True)
            vol = ok.reshape(P, L, G).sum(axis=1)  # (P, G) levels filled per cell
            # the middle of the body's hull in height: its top from the views left over a sofa's
            # back is too high (a wedge over the body), but its lower levels are cut as much
            z_mid = (pts[..., 2].reshape(P, L * G) * ok).sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
            again = []
            for k, j in enumerate(todo):
                cells = vol[k] > 0
                if cells.sum() < LYING_MIN_LENGTH_M * 2 * CENTRE_PROBE_MIN_AREA_M2 / step ** 2:
                    continue
                w, xy = vol[k, cells].astype(float), centre[j] + grid[cells]
                if (cells & edge).any():
                    centre[j] = (w[:, None] * xy).sum(axis=0) / w.sum()
                    again.append(j)
                    continue
                info = races.info[probe[j]]  # a stature from a few frames may be that of a partial hull
                stature = info.stature if info.stature_samples >= STATURE_MIN_SAMPLES else LYING_DEFAULT_STATURE_M
                # where they stood tells the feet after a fall (down within seconds), not after lying down on a bed
                stood = info.stood if info.stood is not None and t - info.stood_t <= LYING_TOPPLE_S else None
                # someone who sat up and lay back (on a sofa or a bed) has their head where their upper body went
                sat = (info.sat if stood is None and info.sat is not None and info.sat_t - info.sat_since >= LYING_SAT_S
                       and t - info.sat_t <= LYING_RECLINE_S else None)
                body = _lying_body(xy, w, step, p.lying_torso_fraction, LYING_LENGTH_OF_STATURE * stature, info.head, stood,
                                   info.guess, info.guess_against >= LYING_GUESS_FLIP, sat)
                if body is not None:
                    out[int(probe[j])] = (*body, float(z_mid[k]))
            todo = np.asarray(again, int)
            if not len(todo):
                break
        return out

    def _columns(self, idx: np.ndarray) -> np.ndarray:
        """(n, 8, 3) corners of the column each race ``idx`` holds its person in: ``claim_radius_m``
        round the race (someone lying down: their body's box), from the floor to 10 cm over their top."""
        races, rad = self.races, self.p.claim_radius_m
        idx = np.asarray(idx, int)
        lo, hi = races.position[idx, :2] - rad, races.position[idx, :2] + rad
        for k, i in enumerate(idx):
            body = races.info[i].body
            if body is not None:
                lo[k], hi[k] = body[:2], body[2:]
        tops = np.array([(races.info[i].top or self.hi[2]) + 0.1 for i in idx])
        corners = np.empty((len(idx), 8, 3))
        corners[:, :, 0] = np.repeat(np.stack([lo[:, 0], hi[:, 0]], axis=1), 4, axis=1)
        corners[:, :, 1] = np.tile(np.repeat(np.stack([lo[:, 1], hi[:, 1]], axis=1), 2, axis=1), (1, 2))
        corners[:, :, 2] = np.tile([0.0, 1.0], 4)[None] * tops[:, None]
        return corners

    def _person_boxes(self) -> list[list[tuple[int, int, int, int] | None]]:
        """Per camera and race, the box in the real (distorted) image of its column (``_columns``): where the person is."""
        R = len(self.races)
        corners = self._columns(np.arange(R))
        out = []
        for c in range(len(self.rig.ids)):
            w, h = self.rig.size[c]
            uv = self.rig.project_image(c, corners.reshape(-1, 3)).reshape(R, 8, 2)
            lo, hi = np.floor(uv.min(axis=1)), np.ceil(uv.max(axis=1)) + 1
            boxes = []
            for (x0, y0), (x1, y1) in zip(lo, hi):
                x0, y0, x1, y1 = max(0, int(x0)), max(0, int(y0)), min(int(w), int(x1)), min(int(h), int(y1))
                boxes.append((x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None)
            out.append(boxes)
        return out

    def _probe_tops(self, xy: np.ndarray | None = None) -> np.ndarray:
        """Height of the top of each race's person, probed along a vertical column at its x-y.

        The column is evaluated with the race's own fitness (motion + its colour) and with motion
        alone; the top is where support ends, going up from the race's mean height.  The paper's race position
        (the middle of the visual hull) sits well below the torso of an upright person, and the
        top tells upright from lying.
        """
        races = self.races
        R = len(races)
        step = 0.05
        z = np.arange(0.0, self.hi[2] + 1e-9, step)
        K = len(z)
        pts = np.empty((R, K, 3))
        pts[:, :, :2] = (races.position[:, :2] if xy is None else xy)[:, None, :]
        pts[:, :, 2] = z[None]
        s = self.fitness.evaluate(pts.reshape(-1, 3), np.repeat(races.ids, K))
        # motion covers the whole moving body (head included), colour only the clothes: the
        # top is where both end (colour alone for a still person)
        per_cam = np.maximum(self.fitness.race_support(s, slice(None)), np.where(s.seen, s.p_mov, 0.0))  # (C, R*K)
        fit = combine(per_cam, s.seen, self.fitness.drop_worst).reshape(R, K)
        views = (per_cam >= self.p.view_support).sum(axis=0).reshape(R, K)
        best = fit.max(axis=1, keepdims=True)
        ok = (fit >= self.floor + 0.5 * (best - self.floor)) & (views >= min(2, int(self.fitness.active.sum())))
        ok &= z[None] <= self.p.max_height_m
        # the neck is narrow: it can fall under the threshold for a step or two (with three
        # cameras, one lost, nearly always), and the top would end at the shoulders; so a run of
        # unsupported heights up to TOP_GAP_M long between supported ones counts as supported
        gap, bridged = int(round(TOP_GAP_M / step)), ok.copy()
        for a in range(1, gap + 1):  # a steps down to support, b steps up to it: a run of a + b - 1
            for b in range(1, gap + 2 - a):
                bridged[:, a:K - b] |= ok[:, :K - a - b] & ok[:, a + b:]
        ok = bridged
        start = np.clip(np.rint(races.position[:, 2] / step).astype(int), 0, K - 1)
        above = np.arange(K)[None] >= start[:, None]
        end = np.where(above & ~ok, np.arange(K)[None], K).min(axis=1)  # first unsupported z above the middle
        return np.maximum(end - 1, start) * step + step / 2

    def _learn_colour(self, t: float, info: RaceInfo, uv: np.ndarray, seen: np.ndarray, fit: np.ndarray, alone: np.ndarray) -> None:
        """Learn the race's colour model once it is seen, then re-learn it every ``colour_relearn_s``
        from the views where it is ``alone`` ((C,) bool: no other race's person overlaps it there;
        where people overlap, the ROI holds both, and a model learnt there takes the other's colours,
        after which the race may follow them).  With no such view, re-learning waits for one."""
        p = self.p
        rois = colour.roi(uv, seen, fit, self.rig.size)
        if info.colour is not None:
            covers = [f.race_cover[info.id] for f in self.frames if f is not None and info.id in f.race_cover]
            if covers and float(np.median(covers)) > p.max_colour_cover:
                # the model matches much of the room (floor, wall): it is no person's colour
                info.colour = None
                info.colour_learned_at = t
                info.colour_rejected += 1
        if info.colour is None:
            if t - info.colour_learned_at < p.colour_relearn_s:
                return
            if t - info.colour_tried_at < 0.5:
                return
            info.colour_tried_at = t
            boxes = colour.learn(colour.cell_histogram(self.frames, uv, seen), p.colour_bin_fraction)
            if boxes:
                info.colour = ColourModel(info.id, boxes)
                info.colour_learned_at = t
        elif t - info.colour_learned_at >= p.colour_relearn_s and alone.any():
            boxes = colour.learn(colour.race_histogram(self.frames, info.id, alone), p.colour_bin_fraction)
            info.colour_learned_at = t
            if boxes:
                info.colour = ColourModel(info.id, boxes)
        if info.colour is not None:
            info.colour.roi = {cid: r for cid, r in zip(self.rig.ids, rois) if r is not None}

    def _deaths(self, t: float) -> list[Track]:
        races, p = self.races, self.p
        if not len(races) or all(r.low_since is None for r in races.info):
            return []
        keep = np.array([
            r.low_since is None or t - r.low_since < (p.death_after_s if r.confirmed else p.confirm_s)
            for r in races.info
        ])
        last = {r.id: (races.position[i], races.velocity[i], float(races.fit[i].max())) for i, r in enumerate(races.info) if not keep[i]}
        gone = races.remove(keep)
        return [self._track(r, t, *last[r.id]) for r in gone if r.confirmed]

    def _merge(self, t: float) -> list[Track]:
        """Two races on one person merge once they stay close for a while; the one with the lower
        smoothed fitness goes (the older one on a tie).  Returns the tracks that went, each with
        ``merged_into`` the race that stays."""
        races, p = self.races, self.p
        if len(races) < 2:
            self._close_since.clear()
            return []
        pos = races.positions()
        d = np.linalg.norm(pos[:, None, :2] - pos[None, :, :2], axis=2)
        ids = [r.id for r in races.info]
        # a body lying on the floor is up to 2 m long: two low races that close are one person
        low = np.array([r.lying or (r.top is not None and r.top < p.lying_top_m) for r in races.info])
        radius = np.where(low[:, None] & low[None, :], p.lying_merge_radius_m, p.merge_radius_m)
        close = {(ids[i], ids[j]) for i, j in zip(*np.nonzero(np.triu(d < radius, 1)))}
        self._close_since = {k: self._close_since.get(k, t) for k in close}
        # two races whose lying probes found the same body (torso points together, or mostly the
        # same box: they may guess different head ends) are one person now
        same: set[tuple[int, int]] = set()  # ... and the older one, who has been followed longer, stays
        lying = [i for i, r in enumerate(races.info) if r.lying and r.centre is not None]
        if len(lying) > 1:
            c = np.array([races.info[i].centre for i in lying])
            dc = np.linalg.norm(c[:, None] - c[None], axis=2)
            b = np.array([races.info[i].body for i in lying])
            lo, hi = np.maximum(b[:, None, :2], b[None, :, :2]), np.minimum(b[:, None, 2:], b[None, :, 2:])
            inter = np.prod(np.clip(hi - lo, 0.0, None), axis=2)
            area = np.prod(b[:, 2:] - b[:, :2], axis=1)
            overlap = inter / np.maximum(np.minimum(area[:, None], area[None]), 1e-9)
            for i, j in zip(*np.nonzero(np.triu((dc < LYING_SAME_BODY_M) | (overlap >= LYING_SAME_BOX), 1))):
                self._close_since[(ids[lying[i]], ids[lying[j]])] = -np.inf
                same.add((ids[lying[i]], ids[lying[j]]))
        quality = {r.id: r.quality for r in races.info}
        # the race that has followed the person better (smoothed best fitness) stays; on a tie the older one
        into: dict[int, int] = {}  # dropped race -> the one it merges into
        for (a, b), since in self._close_since.items():
            if t - since >= p.merge_after_s:
                gone, stays = (max(a, b), min(a, b)) if (a, b) in same else (a, b) if (quality[a], -a) < (quality[b], -b) else (b, a)
                into.setdefault(gone, stays)
        if not into:
            return []
        for gone in list(into):  # a chain (a into b, b into c): a goes on in c
            seen = {gone}
            while into[gone] in into and into[gone] not in seen:
                seen.add(into[gone])
                into[gone] = into[into[gone]]
        keep = np.array([r.id not in into for r in races.info])
        last = {r.id: (races.position[i], races.velocity[i], float(races.fit[i].max())) for i, r in enumerate(races.info) if not keep[i]}
        by_id = {r.id: r for r in races.info}
        for g, st in into.items():  # what tells the head end of a lying body goes on with it, and that it walked
            by_id[st].walked |= by_id[g].walked
            for group in (("head",), ("stood", "stood_t"), ("sat", "sat_since", "sat_t")):
                if getattr(by_id[st], group[0]) is None and getattr(by_id[g], group[0]) is not None:
                    for name in group:
                        setattr(by_id[st], name, getattr(by_id[g], name))
        gone = races.remove(keep)
        self._close_since = {k: v for k, v in self._close_since.items() if not (set(k) & set(into))}
        out = []
        for r in gone:
            if r.confirmed:
                tr = self._track(r, t, *last[r.id])
                tr.merged_into = into[r.id]
                out.append(tr)
        return out

    def _claims(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Per camera, the image box each confirmed race's person occupies: (C, R', 4) with
        x0, y0, x1, y1 in ideal-image pixels, from a box of ``claim_radius_m`` around the race
        from the floor to its top, and the (R',) indices of those races; None without any."""
        races = self.races
        conf = [i for i, r in enumerate(races.info) if r.confirmed]
        if not conf:
            return None
        corners = self._columns(np.asarray(conf)).reshape(-1, 3)
        hom = np.column_stack([corners, np.ones(len(corners))]).T
        q = self.rig.P @ hom  # (C, 3, 8 R')
        z = np.maximum(q[:, 2], 1e-3)
        uv = np.stack([q[:, 0] / z, q[:, 1] / z], axis=-1).reshape(len(self.rig.ids), len(conf), 8, 2)
        return np.concatenate([uv.min(axis=2), uv.max(axis=2)], axis=-1), races.ids[conf]

    def _current_claims(self) -> tuple[np.ndarray, np.ndarray] | None:
        """This step's claims, restricted to races still alive, owners as current race indices."""
        if self._claims_now is None or not len(self.races):
            return None
        ids = self.races.ids  # increasing: races are appended in order of birth
        key = (id(self._claims_now), id(ids))
        if self._claims_cache is not None and self._claims_cache[0] == key:
            return self._claims_cache[1]
        boxes, owner_ids = self._claims_now
        pos = np.minimum(np.searchsorted(ids, owner_ids), len(ids) - 1)
        alive = ids[pos] == owner_ids
        out = (boxes[:, alive], pos[alive]) if alive.any() else None
        self._claims_cache = (key, out, ids, self._claims_now)  # the objects stay alive while cached
        return out

    def _explained(self, explorer: int, scores: Scores, claims: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
        """(C,) whether the explorer's projection in each camera falls on a confirmed race."""
        if claims is None:
            return np.zeros(len(self.rig.ids), bool)
        claims = claims[0]
        uv = scores.uv([explorer])  # (C, 1, 2)
        inside = (uv >= claims[..., :2]).all(axis=-1) & (uv <= claims[..., 2:]).all(axis=-1)
        return inside.any(axis=1)

    def _births(self, t: float, explorers: np.ndarray, fit: np.ndarray, scores: Scores,
                claims: tuple[np.ndarray, np.ndarray] | None, hot: np.ndarray | None = None) -> list[int]:
        """The fittest explorer above the birth threshold that no race covers founds a new race.

        Two more conditions keep phantoms out: enough cameras must see the explorer
        (``birth_min_cameras``: a point seen by one or two cameras only is poorly constrained),
        and in at least two of them its motion must not be explained by a race already tracked
        there (the 'ghost' where the silhouettes of two tracked people cross).
        """
        p, races = self.p, self.races
        cand = np.flatnonzero(fit >= p.birth_threshold) if hot is None else hot
        if not len(cand) or len(races) >= p.max_races:
            return []
        need = min(p.birth_min_cameras, int(self.fitness.active.sum()))
        cand = cand[scores.seen[:, cand].sum(axis=0) >= max(1, need)]
        if not len(cand):
            return []
        if len(races):
            d = explorers[cand, None, :2] - races.positions()[None, :, :2]
            cand = cand[(d * d).sum(axis=2).min(axis=1) > p.cover_radius_m ** 2]
            bodies = [r.body for r in races.info if r.body is not None]
            if bodies and len(cand):  # a body lying down is longer than the cover radius: all of it is covered
                b, e = np.asarray(bodies), explorers[cand, None, :2]
                cand = cand[~((e >= b[None, :, :2]) & (e <= b[None, :, 2:])).all(axis=2).any(axis=1)]
            if not len(cand):
                return []
        best = cand[np.argmax(fit[cand])]
        unexplained = scores.seen[:, best] & ~self._explained(best, scores, claims)
        if claims is not None and unexplained.sum() < min(2, need):
            return []
        near = cand[np.linalg.norm(explorers[cand, :2] - explorers[best, :2], axis=1) < p.cover_radius_m]
        seeds = explorers[near[np.argsort(-fit[near])]]
        info = races.found(seeds, t, self.rng, self.sigma)
        return [info.id]

    # --------------------------------------------------------------- output
    def published_z(self, r: RaceInfo, z_mean: float) -> float:
        """Height of the published point (see TrackerParams.position_model)."""
        if self.p.position_model == "mean" or r.top is None:
            return z_mean
        if r.lying or r.top < self.p.lying_top_m:  # lying down (a body too short for the probe: partly hidden, or its legs healed into a ghost)
            # under the hull's top, or at the middle of the body's hull in height: the former is too high over a
            # sofa (from the views its back leaves the top is a wedge over the body), the latter while the
            # smoothed top still lags a fall (the probe's levels are over the body): the lower of the two
            z = r.top - self.p.lying_torso_depth_m
            return max(z if r.body_z is None else min(z, r.body_z), LYING_PROBE_MIN_Z_M)
        if r.stooped:  # the top is the back, over the torso
            return r.top - self.p.stoop_torso_depth_m
        depth = self.p.head_to_torso_m if r.stature is None else self.p.torso_depth_fraction * r.stature
        return max(r.top - depth, self.p.torso_fraction * r.top)

    def _track(self, r: RaceInfo, t: float, position: np.ndarray, velocity: np.ndarray, best: float) -> Track:
        x, y, z = position + self.p.lead_s * np.array([velocity[0], velocity[1], 0.0])
        if r.centre is not None:
            x, y = float(r.centre[0]), float(r.centre[1])
        z = self.published_z(r, z)
        vx, vy, vz = velocity
        return Track(r.id, float(x), float(y), float(z), float(vx), float(vy), float(vz), best,
                     hsv.display_colour(r.colour.boxes) if r.colour else "#808080", float(t - r.born), list(r.cameras))

    def tracks(self) -> list[Track]:
        t = self._t_prev if self._t_prev is not None else 0.0
        races = self.races
        best = races.fit.max(axis=1) if len(races) else []
        return [self._track(r, t, races.position[i], races.velocity[i], float(best[i]))
                for i, r in enumerate(races.info) if r.confirmed and (r.unseen_since is None or t - r.unseen_since < self.p.unseen_publish_s)]

    def colour_models(self) -> list[ColourModel]:
        """The learned models, each with its person boxes; a confirmed race without a colour yet:
        a model with no boxes, only where the person is (so capture heals no ghost there)."""
        out = []
        for r in self.races.info:
            if r.colour is not None:
                r.colour.person, r.colour.still = r.person, not r.walked
                out.append(r.colour)
            elif r.confirmed and r.person:
                out.append(ColourModel(r.id, [], {}, dict(r.person), not r.walked))
        return out
