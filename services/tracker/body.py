"""The body model: where each tracked person's published point sits and in what posture.

The races of the paper's loop (core.py) follow a person's visual hull; their fitness-weighted
mean is the middle of that hull, well under an upright person's torso, anywhere along a body
lying down, and off-centre when the race lagged behind someone who stopped.  Once per set of
masks, ``BodyModel.update`` probes the hull round every race with the motion fitness (inside a
hull it saturates in every camera) and sets each race's posture:

- the **top** (a vertical column through the race; the neck's gap bridged; for someone still,
  also columns round it, which find the head of a seated person whose race sits on their lap),
  smoothed; while the person walks upright, their **stature**;
- standing or sitting, slow: the **centre** of the hull's section at chest and shoulder height,
  whether they **stoop** (the section just under the top is a back, not a head), and the **seat**
  under them (the bottom of the hull under the chest; the floor for someone standing);
- low (top under ``lying_max_top_m``): a **body lying down**, from the hull's cells at several
  depths under the top (``lying_body``): its box, torso point, head end and height, held for a
  moment when a frame misses it;
- where they last **stood** (which tells the feet of a body found soon after).

``BodyModel.point`` turns that into the published point.  Every parameter is in
``BodyParams`` (the site's ``rooms[].tracker.body``); docs/TRACKER.md explains each mechanism.
"""
from __future__ import annotations

import numpy as np

from ..common.config.body import BodyParams
from .fitness import FitnessModel, combine
from .races import RaceInfo, Races


def lying_body(xy: np.ndarray, w: np.ndarray, p: BodyParams, min_length: float = 0.0,
               head_near: np.ndarray | None = None, feet_near: np.ndarray | None = None,
               guess_near: np.ndarray | None = None, flip: bool = False, min_aspect: float | None = None) -> tuple | None:
    """The torso x-y, the box and the head end (x-y; None when only the profile told it, which
    is not kept from frame to frame) of a body lying down from the cells ``xy``
    (n, 2) of its hull (a grid of ``p.probe_step_m``), each weighted by the levels it fills (n,);
    None when the cells are not a long body (``p.lying_min_length_m`` long, ``min_aspect``, by default
    ``p.lying_min_aspect``, times as long as wide).  The torso is placed as on a body at least ``min_length`` long (the person's
    stature, when known: the cells of one end may be hidden or taken by someone beside them).

    Which end is the head: the end within ``head_keep_m`` of ``head_near`` (where it was
    last frame: the body has not moved), or nearer it by ``feet_margin_m`` with ``head_near``
    on the body's axis (the cells of the head's end are missed this frame: ``head_near`` is kept); else the end
    further from ``feet_near`` (where the person last stood: a fall topples about the feet) when the
    other is within ``feet_near_m`` of it and the two differ by ``feet_margin_m``; else the end
    nearer the peak of the profile along the body (its bulk, chest and hips, is nearer the head
    than the feet; a hull from two views is too coarse for that, hence the other two first).  The
    profile's choice holds to ``guess_near`` (its choice last frame) unless ``flip`` (it has
    disagreed for a while): a frame's profile is noisy; and, as a known head end, it is kept where
    the cells end well short of it.

    Returns (torso, box, head end or None, the profile's guess or None, whether this frame's
    profile disagreed with ``guess_near``)."""
    step = p.probe_step_m
    m = (w[:, None] * xy).sum(axis=0) / w.sum()
    d = xy - m
    cov = (w[:, None, None] * d[:, :, None] * d[:, None, :]).sum(axis=0) / w.sum()
    axis = np.linalg.eigh(cov)[1][:, 1]  # eigenvalues ascending: the long axis is the last
    across = np.array([-axis[1], axis[0]])
    a, b = d @ axis, d @ across
    lo, hi = np.percentile(a, [1, 99])
    length, width = hi - lo + step, float(np.subtract(*np.percentile(b, [99, 1]))) + step
    if length < p.lying_min_length_m or length < (p.lying_min_aspect if min_aspect is None else min_aspect) * width:
        return None
    ends = np.stack([m + (lo - step / 2) * axis, m + (hi + step / 2) * axis])
    sign = 0.0  # +1: the head is at the hi end
    kept = None

    def _end_of(point: np.ndarray) -> float:
        # +1 / -1: the body's end where point is, or whose cells were missed this frame (the end nearer it, with
        # point still on the axis); 0: neither (the body moved)
        d = np.linalg.norm(ends - point, axis=1)
        on_axis = abs(float((point - m) @ across)) < p.head_keep_m
        if d.min() < p.head_keep_m or (d.max() - d.min() >= p.feet_margin_m and on_axis):
            return 1.0 if d[1] < d[0] else -1.0
        return 0.0

    def _short_of(point: np.ndarray, sign: float) -> bool:  # the cells end head_short_m short of point, on the sign's end
        return sign * float((point - ends[1 if sign > 0 else 0]) @ axis) > p.head_short_m

    if head_near is not None:
        sign = _end_of(head_near)
        if sign:
            # cells that end well short of it missed the head's end this frame: the head stays (taking such
            # an end for the head, it crept toward the feet and stayed there: day-in-the-flat's bed, 28 cm)
            kept = head_near if _short_of(head_near, sign) else None
    if not sign and feet_near is not None:
        d = np.linalg.norm(ends - feet_near, axis=1)
        if abs(d[0] - d[1]) > p.feet_margin_m and d.min() < p.feet_near_m:
            sign = 1.0 if d[0] < d[1] else -1.0
    known, disagrees = bool(sign), False
    if not sign:
        edges = np.arange(lo, hi + p.profile_bin_m, p.profile_bin_m)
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
    middle = 0.5 * (lo + hi)
    if kept is not None:  # the cells of the head's end are missed, but where the head is is known: the body reaches it
        k = float((kept - m) @ axis)
        lo, hi = (lo, max(hi, k - step / 2)) if sign > 0 else (min(lo, k + step / 2), hi)
        length, middle = hi - lo + step, 0.5 * (lo + hi)
    # from the head end, and from the feet, as on a body of the person's length: the mean of the two
    # halves the error when the cells of one end are missing (hidden, or not different from the floor)
    torso = m + (middle + sign * (0.5 - p.lying_torso_fraction) * max(length, min_length)) * axis
    margin = step / 2 + p.body_margin_m
    reach = xy if kept is None else np.vstack([xy, kept])
    head = ends[1 if sign > 0 else 0] if kept is None else kept
    return torso, np.concatenate([reach.min(axis=0) - margin, reach.max(axis=0) + margin]), head if known else None, None if known else head, disagrees


def published_z(p: BodyParams, r: RaceInfo, z_mean: float, walking: bool = False) -> float:
    """Height of the published point of race ``r`` whose fitness-weighted mean is at ``z_mean`` (see ``position_model``),
    ``walking`` (faster than ``walking_speed``) or not."""
    if p.position_model == "mean" or r.top is None:
        return z_mean
    if r.lying or r.top < p.lying_top_m:  # lying down (a body too short for the probe: partly hidden, or its legs healed into a ghost)
        # under the hull's top, or at the middle of the body's hull in height: the former is too high over a
        # sofa (from the views its back leaves the top is a wedge over the body), the latter while the
        # smoothed top still lags a fall (the probe's levels are over the body): the lower of the two
        z = r.top - p.lying_torso_depth_m
        return max(z if r.body_z is None else min(z, r.body_z), p.min_z_m)
    if r.stooped:  # the top is the back, over the torso
        return r.top - p.stoop_torso_depth_m
    # a stature learned as someone sat down (the race moved as fast as a walk while the top sank: 1.1-1.4 m for a
    # 1.75 m man) is not theirs: once still, the default's depth unless the race travelled (or while it walks)
    known = r.stature is not None and (not r.sank or r.travelled or walking)
    depth = p.torso_depth_fraction * r.stature if known else p.head_to_torso_m
    z = max(r.top - depth, p.torso_fraction * r.top)
    # nor does one of fewer than stature_min_samples frames outweigh a seat found under them (a sit-down whose
    # sinking no sample saw: 1.45 m for him from 4): the seat rule places them from it, as far as they are taken to sit
    short = known and r.stature_samples < p.stature_min_samples
    if (short or not known) and not walking and r.seat is not None and r.sitting > 0:
        # seated: from the seat up (never higher than the depth above puts it), as far as they are taken to
        # sit, and not once the top rose hold_rise_m over theirs while seated (getting up: the seated point
        # stays low as the top rises)
        share = r.sitting * float(np.clip(1.0 - (r.top - r.seat_top) / max(p.hold_rise_m, 1e-6), 0.0, 1.0))
        return z + share * min(0.0, r.seat + p.seated_torso_fraction * (r.top - r.seat) - z)
    return z


def same_bodies(infos: list[RaceInfo], p: BodyParams) -> list[tuple[int, int]]:
    """Index pairs (i < j) of lying races that found the same body: torso points within
    ``same_body_m``, or boxes overlapping by ``same_box`` of the smaller (they may guess different head ends)."""
    lying = [i for i, r in enumerate(infos) if r.lying and r.centre is not None]
    if len(lying) < 2:
        return []
    c = np.array([infos[i].centre for i in lying])
    dc = np.linalg.norm(c[:, None] - c[None], axis=2)
    b = np.array([infos[i].body for i in lying])
    lo, hi = np.maximum(b[:, None, :2], b[None, :, :2]), np.minimum(b[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=2)
    area = np.prod(b[:, 2:] - b[:, :2], axis=1)
    overlap = inter / np.maximum(np.minimum(area[:, None], area[None]), 1e-9)
    return [(lying[i], lying[j]) for i, j in zip(*np.nonzero(np.triu((dc < p.same_body_m) | (overlap >= p.same_box), 1)))]


class BodyModel:
    """The posture of every race's person, probed from the visual hull once per set of masks."""

    def __init__(self, params: BodyParams, fitness: FitnessModel, races: Races, height: float, floor: float, view_support: float):
        self.p = params
        self.fitness = fitness
        self.races = races
        self.height = height  # the room's: the top's column reaches this high
        self.floor = floor  # the minimum probability of eqs. 2 and 5
        self.view_support = view_support  # a camera supports a column height when its eq. 4 value reaches this
        a = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
        around = np.column_stack([np.cos(a), np.sin(a)])  # (8, 2) unit offsets
        self.ring = np.concatenate([np.zeros((0, 2))] + [around * r for r in params.top_reach_m])  # the columns round a still race (top_reach_m)
        self.seat_ring = np.vstack([np.zeros((1, 2)), around * params.seat_ring_m])  # the seat probe's columns: the centre and a ring
        g = np.arange(-params.centre_half_m, params.centre_half_m + 1e-9, params.probe_step_m)
        gx, gy = np.meshgrid(g, g)
        self.centre_grid = np.column_stack([gx.ravel(), gy.ravel()])  # (G, 2) the centre probe's grid round a person

    # ------------------------------------------------------------------ the entry point
    def update(self, t: float, dt: float, count: int) -> None:
        """Probe and set the posture of the first ``count`` races (those this step's fitness saw)
        at time ``t``, ``dt`` after the previous set of masks."""
        p, races = self.p, self.races
        speed = np.linalg.norm(races.velocity[:, :2], axis=1)
        tops = self._probe_tops()
        # the probe's levels are fractions of the person's height: the smoothed top (probed through
        # the person's middle) rather than this column's, which misses the narrow head when the race is off-centre
        heights = np.array([tops[r] if info.top is None else info.top for r, info in enumerate(races.info)])
        limit = self._lying_limit(t)
        bodies = self._probe_lying(t, heights, speed, limit) if p.centre_probe else {}
        # the top of the hull round the race, for no one whose body lying down was just found
        tops, at = self._reach_tops(t, tops, speed, np.isin(np.arange(len(races)), list(bodies)))
        centres, stooped = self._probe_centres(heights, speed, at) if p.centre_probe else (np.full((len(races), 2), np.nan), np.zeros(len(races), bool))
        held = set()
        for r, info in enumerate(races.info[:count]):
            # a body missed for a moment (a view's hull left out, a hole) is still there: the race has not moved off
            # (slow, or sliding along the body: inside its box) and the person is not getting up (the top no higher
            # than when the body was found)
            on_body = info.body is not None and bool(np.all(races.position[r, :2] >= info.body[:2]) and np.all(races.position[r, :2] <= info.body[2:]))
            if (r not in bodies and info.body is not None and info.body_found_within(t, p.hold_s)
                    and (speed[r] < p.falling_speed or on_body) and heights[r] < min(limit[r], info.body_seen[2] + p.hold_rise_m)):
                bodies[r] = (info.body_seen[1], info.body, info.head, info.guess, False, info.body_z)
                held.add(r)
        for r, body in bodies.items():
            centres[r] = body[0]
        found = ~np.isnan(centres).any(axis=1)
        if found.any():  # the head is narrow: probe the top again through the middle of the person (the higher of the two columns)
            tops = np.where(found, np.maximum(tops, self._probe_tops(np.where(found[:, None], centres, races.position[:, :2]))), tops)
        weights = np.ones(len(races))
        for r, info in enumerate(races.info[:count]):
            a = weights[r] = 1.0 if info.top is None or dt <= 0 else min(1.0, dt / max(p.top_smoothing_s, 1e-6))
            before = info.top
            info.top = float(tops[r]) if info.top is None else (1 - a) * info.top + a * float(tops[r])
            # walking upright: the top is their stature (not sitting down or lying on a sofa, the race
            # moving as fast along the body; a top well under the stature learned so far is not a walk)
            upright = info.top >= max(p.upright_min_top_m, p.standing_fraction * (info.stature or 0.0)) and r not in bodies
            # a top rising faster than a walk's is someone getting up (fall-getup: 1.22 m learned for 1.68 m)
            rising = before is not None and dt > 0 and info.top - before > p.walk_top_speed * dt
            if rising:
                info.rising_t = t
            if speed[r] >= p.walking_speed and upright and not rising:
                info.stature = info.top if info.stature is None else 0.95 * info.stature + 0.05 * info.top
                info.stature_samples += 1
                info.walked = info.walked or info.stature_samples >= p.walked_frames
                # a sit-down moves the race as fast as a walk while the top sinks
                info.sank = info.sank or (before is not None and dt > 0 and before - info.top > p.walk_top_speed * dt)
                if info.walk_from is None:
                    info.walk_from = races.position[r, :2].copy()
            if info.walk_from is not None:  # where it has been since: a naming is judged by all of it
                xy = races.position[r, :2]
                lo, hi = (info.walk_from, info.walk_from) if info.walk_box is None else (info.walk_box[:2], info.walk_box[2:])
                info.walk_box = np.concatenate([np.minimum(lo, xy), np.maximum(hi, xy)])
            if info.walked and not info.travelled and info.walk_from is not None:  # walked by a merge: travelled came with it
                # a walk goes somewhere: a race converging on a still blob (a ghost) moves fast at birth, but not far
                step = races.position[r, :2] - info.walk_from
                info.travelled = float(step @ step) >= p.travelled_m ** 2
            info.centre = None if np.isnan(centres[r]).any() else centres[r]
            info.stooped = bool(stooped[r])
            info.body = bodies[r][1] if r in bodies else None
            if r not in bodies:
                info.body_z = None
            else:  # smoothed as the top
                info.body_z = bodies[r][5] if info.body_z is None else (1 - a) * info.body_z + a * bodies[r][5]
            if r in bodies and r not in held:  # kept while the body is missed for a frame
                if not info.body_found_within(t, p.hold_s) or info.body_top is None:
                    info.body_top = float(heights[r])
                else:  # the body's level, smoothed over hold_s: a top rising off it is someone getting up
                    b = min(1.0, (t - info.body_seen[0]) / max(p.hold_s, 1e-6))
                    info.body_top = (1 - b) * info.body_top + b * float(heights[r])
                info.body_seen = (t, bodies[r][0], float(heights[r]), bodies[r][1])
                info.head, guess, disagrees = bodies[r][2:5]
                info.guess_against = 0 if guess is None or not disagrees or info.guess_against >= p.guess_flip_frames else info.guess_against + 1
                info.guess = guess
            standing = info.top >= p.standing_fraction * (info.stature or p.default_stature_m)
            if standing and speed[r] < p.walking_speed:
                # standing (not walking, not toppling): where the feet will be if they fall
                info.stood = (races.position[r, :2] if info.centre is None else info.centre).copy()
                info.stood_t = t
                info.head = info.guess = None
        self._update_seats(t, dt, weights, speed, bodies, count)

    def _update_seats(self, t: float, dt: float, a: np.ndarray, speed: np.ndarray, bodies: dict, count: int) -> None:
        """The seat under each of the first ``count`` races whose person is upright, still and centred (not lying
        in ``bodies``, not stooping) at ``t``, ``dt`` after the last set of masks, and how far each is taken to sit
        on it (0-1).  A frame that finds a seat between ``seat_min_m`` and ``seat_max_m`` with a lap on it smooths
        its height and the top in as the top is smoothed (weights ``a``, (R,)) and moves the share toward 1 over
        ``seat_smoothing_s``; one whose hull reaches the floor (standing) or whose top rises faster than a walk's
        (getting up) takes it back as fast as the top is smoothed; one with no lap, or whose chest is not
        supported, leaves both as they were; a race not probed for ``hold_s`` (walking, lying, its centre
        missed) has no seat."""
        p, infos = self.p, self.races.info
        up = [r for r, info in enumerate(infos[:count]) if info.centre is not None and r not in bodies and not info.stooped
              and speed[r] < p.walking_speed and info.top >= p.upright_min_top_m]
        seats, laps = self._probe_seats(np.array([infos[r].centre for r in up]).reshape(-1, 2), np.asarray(up, int)) if up else ([], [])
        b = 1.0 if dt <= 0 else min(1.0, dt / max(p.seat_smoothing_s, 1e-6))
        for r, z, lap in zip(up, seats, laps):
            info = infos[r]
            if np.isnan(z):  # the chest not supported: nothing said
                continue
            info.seat_t = t
            if not p.seat_min_m <= z <= p.seat_max_m or info.rising_t == t:  # standing, or getting up
                info.sitting *= 1.0 - a[r]
            elif lap:
                fresh = info.seat is None
                info.seat = float(z) if fresh else (1 - a[r]) * info.seat + a[r] * float(z)
                info.seat_top = info.top if fresh else (1 - a[r]) * info.seat_top + a[r] * info.top
                info.sitting += b * (1.0 - info.sitting)
        for info in infos[:count]:
            if t - info.seat_t > p.hold_s:
                info.seat, info.seat_top, info.sitting = None, None, 0.0

    def point(self, r: RaceInfo, position: np.ndarray, velocity: np.ndarray) -> tuple[float, float, float]:
        """The published x, y, z of race ``r`` at ``position`` (its fitness-weighted mean) moving at ``velocity``."""
        x, y, z = position + self.p.lead_s * np.array([velocity[0], velocity[1], 0.0])
        if r.centre is not None:
            x, y = float(r.centre[0]), float(r.centre[1])
        walking = float(np.hypot(velocity[0], velocity[1])) >= self.p.walking_speed
        return float(x), float(y), float(published_z(self.p, r, z, walking))

    # ------------------------------------------------------------------ probes
    def _probe_centres(self, tops: np.ndarray, speed: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R, 2) x-y centre of each upright, slow race's person (nan where not probed; ``speed``: the races' x-y
        speeds; ``at``: where each race's person is, the middle of the grid), and (R,)
        whether they stoop (their hull's section ``stoop_depth_m`` under the top is a back, not a head).

        Inside a person's visual hull the motion fitness saturates (every 5 x 5 box is full), so
        nothing pulls a race to the middle of its person: one that lagged behind someone who
        stopped stays off-centre by up to the hull's half-width.  The centre of the saturated
        part of a horizontal grid round ``at``, at chest and shoulder height, is the hull's
        middle.  Motion only (colour masks also hold arms and the floor near feet); grid points
        nearer another race are not this race's; people lying down (long hulls) and walking
        (frame differencing trails them) are left to the race mean.
        """
        races, p = self.races, self.p
        R = len(races)
        out, stooped = np.full((R, 2), np.nan), np.zeros(R, bool)
        probe = np.flatnonzero((tops >= p.lying_top_m) & (speed < p.walking_speed))
        if not len(probe) or self.fitness.active.sum() < 2:
            return out, stooped
        step, grid = p.probe_step_m, self.centre_grid
        G, L = len(grid), len(p.centre_levels)
        P = len(probe)
        rivals = np.ones((P, R), bool)  # a grid point nearer another race belongs to that one
        rivals[np.arange(P), probe] = False
        edge = np.tile((np.abs(grid) > p.centre_half_m - step / 2).any(axis=1), L)

        def section(middle: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            # the hull's section round middle (len(which), 2) for the probed races which: its centre, its
            # point count, and whether it is open (the views left after one was left out do not close
            # it: two of them look along one direction, and where it reaches the grid's edge its centre
            # is the grid's, not the person's)
            pts = np.empty((len(which), L, G, 3))
            pts[..., :2] = middle[:, None, None] + grid[None, None]
            pts[..., 2] = (np.asarray(p.centre_levels)[None, :] * tops[probe[which], None])[:, :, None]
            ok, n, use = self._saturated(pts.reshape(len(which), L * G, 3), probe[which], rivals[which],
                                         L * p.centre_min_area_m2 / step ** 2)
            xy = pts[..., :2].reshape(len(which), L * G, 2)
            return (xy * ok[..., None]).sum(axis=1) / np.maximum(n, 1)[:, None], n, (use > 0) & (ok & edge[None]).any(axis=1)

        def found(middle: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # the section round middle, once more round what was found where it is open and holds enough
            # (a race on a seated person's lap has their torso at the grid's edge): its centre and whether it is the person's
            centre, n, open_ = section(middle, which)
            again = np.flatnonzero(open_ & (n >= p.centre_min_points))
            if len(again):
                centre[again], n[again], open_[again] = section(centre[again], which[again])
            return centre, (n >= p.centre_min_points) & ~open_

        centre, ok = found(at[probe], np.arange(P))
        # where the top's column was raised off the race (see _reach_tops) onto the room (a wall in the colours of a
        # white shirt) the grid round it can miss the person: round the race itself
        retry = np.flatnonzero(~ok & (at[probe] != races.position[probe, :2]).any(axis=1))
        if len(retry):
            centre[retry], ok[retry] = found(races.position[probe[retry], :2], retry)
        out[probe] = np.where(ok[:, None], centre, np.nan)
        tall = np.flatnonzero(tops[probe] >= p.upright_min_top_m)
        if len(tall):  # the section just under the top: a head, or the back of someone bending down
            slab = np.empty((len(tall), G, 3))
            slab[..., :2] = at[probe[tall], None] + grid[None]
            slab[..., 2] = (tops[probe[tall]] - p.stoop_depth_m)[:, None]
            _, n, _ = self._saturated(slab, probe[tall], rivals[tall], 0)  # every view: a head cut by one is no back
            stooped[probe[tall]] = n * step ** 2 >= p.stoop_min_area_m2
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
        ok = ((totals >= self.p.saturation * counts) & (counts >= 2)).reshape(-1, P, N)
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

    def _lying_limit(self, t: float) -> np.ndarray:
        """(R,) the top under which each race is probed for a body lying down: ``lying_max_top_m``;
        for one whose body was found in the last ``hold_s``, up to ``lying_keep_m`` more, but no more
        than ``hold_rise_m`` over its top while found (smoothed over ``hold_s``: someone getting up is not held)."""
        p = self.p
        level = np.array([-np.inf if not info.body_found_within(t, p.hold_s)
                          else info.body_seen[2] if info.body_top is None else info.body_top for info in self.races.info], float)
        return np.maximum(p.lying_max_top_m, np.minimum(p.lying_max_top_m + p.lying_keep_m, level + p.hold_rise_m))

    def _probe_lying(self, t: float, tops: np.ndarray, speed: np.ndarray, limit: np.ndarray) -> dict[int, tuple]:
        """{race index: what ``lying_body`` found (torso x-y, body box x0, y0, x1, y1, head end,
        the profile's guess, whether the profile disagreed) and the mean height of the probe points
        inside the body's hull} for each low race (top under ``limit``, (R,)) whose person lies down.

        The hull of someone lying (on the floor, a bed, a sofa) is a long body in the top
        30 cm of its height; the race's mean sits anywhere along it (the middle of the hull, or
        the legs of a second race).  A grid of ``lying_half_m`` round the race at ``lying_depths_m`` under its top
        gives the body's cells; its long axis is the principal axis of those cells, weighted by
        the levels each fills.  Upright and sitting people (a short hull in their top 30 cm) are left to the centre probe.
        """
        races, p = self.races, self.p
        # not only slow ones: a race drifts along a lying body; but not while falling (the hull is not yet a body)
        probe = np.flatnonzero((tops < limit) & (speed < p.falling_speed))
        if not len(probe) or self.fitness.active.sum() < 2:
            return {}
        step = p.probe_step_m
        g = np.arange(-p.lying_half_m, p.lying_half_m + 1e-9, step)
        gx, gy = np.meshgrid(g, g)
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        edge = (np.abs(grid) > p.lying_half_m - step / 2).any(axis=1)
        depths = np.asarray(p.lying_depths_m)
        G, L = len(grid), len(depths)
        # someone upright or crouching beside the body is not part of it (a second race on the body has its top)
        rivals = tops[None, :] >= tops[probe, None] + p.rival_above_m  # (P, R)
        centre = races.position[probe, :2].copy()
        out: dict[int, tuple] = {}
        todo = np.arange(len(probe))
        for _ in range(2):  # a body reaching the grid's edge: once more, round its cells
            P = len(todo)
            pts = np.empty((P, L, G, 3))
            pts[..., :2] = centre[todo, None, None] + grid[None, None]
            pts[..., 2] = np.maximum(tops[probe[todo], None] - depths[None], p.min_z_m)[:, :, None]
            ok, _, _ = self._saturated(pts.reshape(P, L * G, 3), probe[todo], rivals[todo], L * p.lying_min_area_m2 / step ** 2,
                                       p.rival_radius_m, two_hidden=True)
            vol = ok.reshape(P, L, G).sum(axis=1)  # (P, G) levels filled per cell
            # the middle of the body's hull in height: its top from the views left over a sofa's
            # back is too high (a wedge over the body), but its lower levels are cut as much
            z_mid = (pts[..., 2].reshape(P, L * G) * ok).sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
            again = []
            for k, j in enumerate(todo):
                cells = vol[k] > 0
                if cells.sum() < p.lying_min_length_m * 2 * p.centre_min_area_m2 / step ** 2:
                    continue
                w, xy = vol[k, cells].astype(float), centre[j] + grid[cells]
                if (cells & edge).any():
                    centre[j] = (w[:, None] * xy).sum(axis=0) / w.sum()
                    again.append(j)
                    continue
                info = races.info[probe[j]]  # a stature from a few frames may be that of a partial hull
                stature = info.stature if info.stature_samples >= p.stature_min_samples else p.default_stature_m
                # where they stood tells the feet after a fall (down within seconds), not after lying down on a bed
                stood = info.stood if info.stood is not None and t - info.stood_t <= p.topple_s else None
                # a body found in the last hold_s on furniture (its top over lying_top_m) is kept a little wider: on a
                # sofa against a wall the hull from the views left is 0.65-0.75 m wide for a 1.5 m body and its aspect
                # flickers across the limit (on the floor every view sees the body; someone getting up off it, their
                # legs healed into the background, leaves a short wide hull that is not a body any more)
                kept = info.body_found_within(t, p.hold_s) and (info.body_top or 0.0) >= p.lying_top_m
                body = lying_body(xy, w, p, p.lying_length_of_stature * stature, info.head, stood,
                                  info.guess, info.guess_against >= p.guess_flip_frames,
                                  p.lying_keep_aspect if kept else p.lying_min_aspect)
                if body is not None:
                    out[int(probe[j])] = (*body, float(z_mid[k]))
            todo = np.asarray(again, int)
            if not len(todo):
                break
        return out

    def _reach_tops(self, t: float, tops: np.ndarray, speed: np.ndarray, lying: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``tops`` (R,), each race's column top, raised to the top of its person's hull round it
        for the races standing or sitting still (slow, top over ``lying_top_m``, no body lying down
        found now (``lying``, (R,)) or in the last ``reach_after_lying_s``): the highest column on the rings of
        ``top_reach_m`` that is nearer this race than any other, where it is ``top_missed_m`` over
        the race's own and over ``upright_min_top_m`` (someone sitting up or standing: see
        ``BodyParams.top_missed_m``); and (R, 2) where each race's person is: that column's x-y
        where it was raised, else the race's."""
        races, p = self.races, self.p
        at = races.position[:, :2].copy()
        # not someone lying (on a sofa the hull's top is a wedge over the body: lifted over lying_max_top_m,
        # a race on their legs was taken for someone sitting there, 5-8 s at their legs)
        lay = lying | np.array([info.body is not None or info.body_found_within(t, p.reach_after_lying_s)
                                for info in races.info], bool)
        probe = np.flatnonzero((tops >= p.lying_top_m) & (speed < p.walking_speed) & ~lay)
        if not len(probe) or not len(self.ring):
            return tops, at
        xy = races.position[:, None, :2] + self.ring[None]  # (R, Q, 2)
        near = self._probe_tops(xy[probe], probe)  # (P, Q)
        pos = races.position[:, :2]
        d = ((xy[probe, :, None] - pos[None, None]) ** 2).sum(axis=-1)  # (P, Q, R)
        own = d[np.arange(len(probe)), :, probe]  # (P, Q)
        d[np.arange(len(probe)), :, probe] = np.inf
        near = np.where(own <= d.min(axis=2), near, -np.inf)
        best = near.argmax(axis=1)
        near = near[np.arange(len(probe)), best]
        raised = (near >= tops[probe] + p.top_missed_m) & (near >= p.upright_min_top_m)
        out = tops.copy()
        out[probe] = np.where(raised, near, tops[probe])
        at[probe[raised]] = xy[probe[raised], best[raised]]
        return out, at

    def _probe_tops(self, xy: np.ndarray | None = None, which: np.ndarray | None = None) -> np.ndarray:
        """Height of the top of each race's person, probed along a vertical column at its x-y
        (``xy`` (R, 2); or (P, Q, 2): Q columns for each of the races ``which``, giving (P, Q)).

        The column is evaluated with the race's own fitness (motion + its colour) and with motion
        alone; the top is where support ends, going up from the race's mean height.  The paper's race position
        (the middle of the visual hull) sits well below the torso of an upright person, and the
        top tells upright from lying.
        """
        races, p = self.races, self.p
        which = np.arange(len(races)) if which is None else which
        xy = races.position[:, :2] if xy is None else xy
        ok = self._column_support(xy, which)
        K, Q, step = ok.shape[1], xy.reshape(len(which), -1, 2).shape[1], p.probe_step_m
        start = np.clip(np.rint(np.repeat(races.position[which, 2], Q) / step).astype(int), 0, K - 1)
        above = np.arange(K)[None] >= start[:, None]
        end = np.where(above & ~ok, np.arange(K)[None], K).min(axis=1)  # first unsupported z above the middle
        return (np.maximum(end - 1, start) * step + step / 2).reshape(xy.shape[:-1])

    def _probe_seats(self, centres: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(len(which),) the height of the seat of each of the races ``which`` (someone upright and
        still, centred at ``centres`` (len(which), 2)): the bottom of their hull under the torso, the
        median over a column through the centre and a ring of ``seat_ring_m`` round it of where the support
        that reaches the chest (``centre_levels[0]`` of the top) ends going down; nan where the
        chest is not supported, 0 for someone standing (their legs reach the floor); and (len(which),) whether
        there is a lap on it (the hull's largest section at ``seat_lap_m`` over it is larger than at the chest
        and than ``seat_lap_min_m2``: not a standing person whose lower legs the masks lost)."""
        races, p, ring = self.races, self.p, self.seat_ring
        ok = self._column_support(centres[:, None] + ring[None], which)  # (P * Q, K)
        K, Q, step = ok.shape[1], len(ring), p.probe_step_m
        chest = np.repeat(np.clip(np.rint(p.centre_levels[0] * np.asarray([races.info[r].top for r in which], float) / step).astype(int), 0, K - 1), Q)
        below = np.arange(K)[None] <= chest[:, None]
        bottom = np.where(below & ~ok, np.arange(K)[None], -1).max(axis=1) + 1  # first supported z of the run up to the chest
        seat = np.where(ok[np.arange(len(ok)), chest], bottom * step, np.nan).reshape(len(which), Q)
        none = np.isnan(seat).all(axis=1)
        seat = np.where(none, np.nan, np.nanmedian(np.where(none[:, None], 0.0, seat), axis=1))
        # a seat has a lap on it: the hull's largest section at seat_lap_m over it (the thighs, forward) is larger
        # than at the chest and than seat_lap_min_m2; a standing person whose feet the masks lost (taken into the
        # background, or the floor's colour) ends over the floor too, but their legs' section is small
        lap = np.zeros(len(which), bool)
        maybe = np.flatnonzero((seat >= p.seat_min_m) & (seat <= p.seat_max_m))
        if len(maybe):
            grid = self.centre_grid
            levels = np.concatenate([seat[maybe, None] + np.asarray(p.seat_lap_m)[None],
                                     p.centre_levels[0] * np.asarray([races.info[which[k]].top for k in maybe], float)[:, None]], axis=1)
            L = levels.shape[1]
            pts = np.empty((len(maybe), L, len(grid), 3))
            pts[..., :2] = centres[maybe, None, None] + grid[None, None]
            pts[..., 2] = levels[:, :, None]
            rivals = np.ones((len(maybe), len(races)), bool)
            rivals[np.arange(len(maybe)), which[maybe]] = False
            inside, _, _ = self._saturated(pts.reshape(len(maybe), -1, 3), which[maybe], rivals, 0)
            area = inside.reshape(len(maybe), L, -1).sum(axis=2) * step ** 2
            lap[maybe] = (area[:, :-1].max(axis=1) >= np.maximum(p.seat_lap_min_m2, area[:, -1]))
        return seat, lap

    def _column_support(self, xy: np.ndarray, which: np.ndarray) -> np.ndarray:
        """(P * Q, K) whether each height (``probe_step_m`` apart, from the floor to the room's height) of
        the columns at ``xy`` ((P, 2) or (P, Q, 2), Q columns for each of the races ``which``) is
        inside the race's person: the race's own fitness (motion + its colour) or motion alone reaches
        half way from the floor probability to the column's best, in two views at least; the neck's gap bridged."""
        races, p = self.races, self.p
        xy = xy.reshape(len(which), -1, 2)
        Q = xy.shape[1]
        R = len(which) * Q  # columns
        step = p.probe_step_m
        z = np.arange(0.0, self.height + 1e-9, step)
        K = len(z)
        pts = np.empty((R, K, 3))
        pts[:, :, :2] = xy.reshape(R, 2)[:, None, :]
        pts[:, :, 2] = z[None]
        s = self.fitness.evaluate(pts.reshape(-1, 3), np.repeat(np.repeat(races.ids[which], Q), K))
        # motion covers the whole moving body (head included), colour only the clothes: the
        # top is where both end (colour alone for a still person)
        per_cam = np.maximum(self.fitness.race_support(s, slice(None)), np.where(s.seen, s.p_mov, 0.0))  # (C, R*K)
        fit = combine(per_cam, s.seen, self.fitness.drop_worst).reshape(R, K)
        views = (per_cam >= self.view_support).sum(axis=0).reshape(R, K)
        best = fit.max(axis=1, keepdims=True)
        ok = (fit >= self.floor + 0.5 * (best - self.floor)) & (views >= min(2, int(self.fitness.active.sum())))
        ok &= z[None] <= p.max_height_m
        # the neck is narrow: it can fall under the threshold for a step or two (with three
        # cameras, one lost, nearly always), and the top would end at the shoulders; so a run of
        # unsupported heights up to top_gap_m long between supported ones counts as supported
        gap, bridged = int(round(p.top_gap_m / step)), ok.copy()
        for a in range(1, gap + 1):  # a steps down to support, b steps up to it: a run of a + b - 1
            for b in range(1, gap + 2 - a):
                bridged[:, a:K - b] |= ok[:, :K - a - b] & ok[:, a + b:]
        return bridged
