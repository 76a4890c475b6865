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

Where each race's published point sits and in what posture (top, centre, stoop, a body lying
down) is the body model's (body.py), updated once per set of masks.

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
from .body import BodyModel, same_bodies
from .explorers import Explorers
from .fitness import CameraRig, FitnessModel, Scores, combine
from .races import RaceInfo, Races


@dataclass
class TrackerOutput:
    t: float
    iteration: int
    tracks: list[Track]
    lost: list[Track]  # confirmed tracks that died in this step, with their last state
    models: list[ColourModel]
    born: list[int] = field(default_factory=list)


class TrackerCore:
    def __init__(self, room: Room, cameras: dict[str, Camera], params: TrackerParams | None = None, seed: int | None = None,
                 first_id: int = 1):
        """``first_id``: the first race's id (the service's differs at each start: see ``TrackerService``)."""
        self.room = room
        self.p = params or room.tracker
        p = self.p
        self.rig = CameraRig(cameras)
        self.lo = np.array(room.bounds.min, float)
        self.hi = np.array(room.bounds.max, float)
        self.fitness = FitnessModel(self.rig, p.neighbourhood_px, p.drop_worst_camera)
        self.explorers = Explorers(self.rig.cameras, self.lo, self.hi, p.explorers, p.abduction_fraction)
        self.races = Races(p.race_size, self.lo, self.hi, first_id)
        self.rng = np.random.default_rng(p.seed if seed is None else seed)
        self.sigma = np.array(p.thermal_sigma_m, float)
        self.floor = 1.0 / (p.neighbourhood_px ** 2)  # the minimum probability of eqs. 2 and 5
        self.body = BodyModel(p.body, self.fitness, self.races, float(self.hi[2]), self.floor, p.view_support)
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
        lost: list[Track] = self._ghost_deaths(t)
        born: list[int] = []
        self._claims_now = self._claims(t)  # image boxes of the people tracked: once per set of masks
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
        due = []
        for r, (b, v, info) in enumerate(zip(best, views, self.races.info)):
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
                    due.append(r)
        if due:  # a race joined to a tracked person through the visual hull is their limb: not published while joined
            joined = self._joined(self.races.positions()[due])
            for r in np.asarray(due)[~joined]:
                self.races.info[r].confirmed = True

    def _per_step(self, t: float) -> None:
        """Once per set of masks: each race's posture (the body model), cameras used, colour learning and ROIs."""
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
        # where each person is (from the posture of the previous set of masks), then their posture now
        people = self._person_boxes(t)
        crowded = colour.overlapping(people)  # (C, R): views where another race's person overlaps
        self.body.update(t, self._dt_step, R)
        for r, info in enumerate(races.info[:R]):
            info.cameras = [cid for c, cid in enumerate(self.rig.ids) if self.fitness.active[c] and seen[c, r].mean() > 0.5]
            self._learn_colour(t, r, info, uv[:, r], seen[:, r], races.fit[r], ~crowded[:, r])
            info.person = {cid: people[c][r] for c, cid in enumerate(self.rig.ids) if people[c][r] is not None}

    def _columns(self, t: float, idx: np.ndarray) -> np.ndarray:
        """(n, 8, 3) corners of the column each race ``idx`` holds its person in at ``t``: ``claim_radius_m``
        round the race (someone lying down: their body's box; someone who sat up from it in the last
        ``body.hold_s``: that box too), from the floor to 10 cm over their top."""
        races, rad = self.races, self.p.claim_radius_m
        idx = np.asarray(idx, int)
        lo, hi = races.position[idx, :2] - rad, races.position[idx, :2] + rad
        for k, i in enumerate(idx):
            info = races.info[i]
            if info.body is not None:
                lo[k], hi[k] = info.body[:2], info.body[2:]
            elif (body := info.sat_up_from(t, self.p.body.hold_s, self.p.body.hold_rise_m)) is not None:  # sitting up from it: the race moves
                lo[k], hi[k] = np.minimum(lo[k], body[:2]), np.maximum(hi[k], body[2:])  # to the upper body, the legs stay
        tops = np.array([(races.info[i].top or self.hi[2]) + 0.1 for i in idx])
        corners = np.empty((len(idx), 8, 3))
        corners[:, :, 0] = np.repeat(np.stack([lo[:, 0], hi[:, 0]], axis=1), 4, axis=1)
        corners[:, :, 1] = np.tile(np.repeat(np.stack([lo[:, 1], hi[:, 1]], axis=1), 2, axis=1), (1, 2))
        corners[:, :, 2] = np.tile([0.0, 1.0], 4)[None] * tops[:, None]
        return corners

    def _person_boxes(self, t: float) -> list[list[tuple[int, int, int, int] | None]]:
        """Per camera and race, the box in the real (distorted) image of its column (``_columns``): where the person is."""
        R = len(self.races)
        corners = self._columns(t, np.arange(R))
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

    def _learnt_on_ghost(self, r: int, info: RaceInfo) -> bool:
        """Capture named the race (``MaskFrame.room_colours``: its colours are the room's on what would
        otherwise be someone's colour ghost, or on an outline ghost that only its box keeps) in at least two
        views, and in every view that named it everywhere it has been since its walk began (``walk_box``, at
        its height now) lies inside its person box: it walked along that ghost as it appeared, never from
        anywhere else.  Not believed: someone of the room's colours who walked in and fell or lay down by a
        ghost (they walked from elsewhere), a walk along one view's line of sight (one view alone cannot tell
        it from a step; two can, and a room watched by one camera is never judged), and a race on a body
        lying down (the lying probe finds one under it): someone who fell is kept, whatever capture says."""
        if info.walk_box is None or info.body is not None:
            return False
        named = [(c, cid) for c, (cid, f) in enumerate(zip(self.rig.ids, self.frames))
                 if f is not None and info.id in f.room_colours]
        if len(named) < max(2, self.p.min_views):
            return False
        x0, y0, x1, y1 = info.walk_box
        z = self.races.position[r, 2]
        corners = np.array([[x0, y0, z], [x1, y0, z], [x0, y1, z], [x1, y1, z]])
        for c, cid in named:
            box = info.person.get(cid)
            # a view tells only what it sees: where the walk leaves the image, its person box (clipped to the image) does too
            uv = np.clip(self.rig.project_image(c, corners), 0.0, np.asarray(self.rig.size[c], float) - 1.0)
            if box is None or not _inside(uv, box).all():
                return False
        return True

    def _learn_colour(self, t: float, r: int, info: RaceInfo, uv: np.ndarray, seen: np.ndarray, fit: np.ndarray, alone: np.ndarray) -> None:
        """Learn the race's colour model once it is seen, then re-learn it every ``colour_relearn_s``
        from the views where it is ``alone`` ((C,) bool: no other race's person overlaps it there;
        where people overlap, the ROI holds both, and a model learnt there takes the other's colours,
        after which the race may follow them).  With no such view, re-learning waits for one."""
        p = self.p
        rois = colour.roi(uv, seen, fit, self.rig.size)
        if info.colour is not None:
            covers = [f.race_cover[info.id] for f in self.frames if f is not None and info.id in f.race_cover]
            learnt_room = self._learnt_on_ghost(r, info)
            if learnt_room:  # its colours are the room's on someone's ghost in its box, where all its walk was: it
                # learnt them there, and what it walked was the ghost (sliding over it as it appeared): no one's walk
                info.walked = info.travelled = info.sank = False
                info.stature, info.stature_samples, info.walk_from, info.walk_box = None, 0, None, None
            if (covers and float(np.median(covers)) > p.max_colour_cover) or learnt_room:
                # the model matches much of the room (floor, wall), or the room's colours on a ghost: no person's colour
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
        return self._remove(t, keep)

    def _remove(self, t: float, keep: np.ndarray) -> list[Track]:
        """Remove the races where ``keep`` is False; the confirmed ones, as tracks with their last state."""
        races = self.races
        last = {r.id: (races.position[i], races.velocity[i], float(races.fit[i].max())) for i, r in enumerate(races.info) if not keep[i]}
        return [self._track(r, t, *last[r.id]) for r in races.remove(keep) if r.confirmed]

    def _ghost_deaths(self, t: float) -> list[Track]:
        """Races that stood on ghosts die with them.

        Capture reports the boxes of the blobs it healed as ghosts (what its background held of
        someone who has gone: ``MaskFrame.ghosts``).  A race born there learned the room's colours
        (the armchair the ghost sat in) and would live on them and on what is left of the ghost,
        sinking as that goes.  One that has not walked anywhere (``travelled``: a race that did is
        a person, and what heals near it is not them), whose position fell in such a box, with
        motion there within ``ghost_window_s`` before and none now (under ``still_motion``: the
        blob was its motion; a still person carried by colour has had none for longer), in
        ``min_views`` of the cameras online within ``ghost_window_s``, dies, reported as lost like any death; unless
        one of its individuals is on someone (motion fitness over ``birth_threshold`` in these
        masks, all views together: a person getting up beside the ghost of where they lay, whom
        the race goes on to follow), and that individual is not within ``cover_radius_m`` of another
        published race that stays (the person is followed already: a race on the ghost of a body that
        lay on a sofa, spared for the person sitting up beside it, hopped onto the next piece of the
        ghost as that person left it, and lived 1.3 s longer).  Not while masks are unreliable (a lighting change, a camera
        learning its background): nobody dies then.
        """
        races, p = self.races, self.p
        if p.ghost_window_s <= 0 or not len(races):
            return []
        R, M = len(races), races.size
        reported = any(f is not None and f.ghosts for f in self.frames)
        watched = reported or any(r.ghost_seen for r in races.info)
        pts = np.concatenate([races.position, races.pop.reshape(-1, 3)]) if watched else races.position
        scores = self.fitness.evaluate(pts)  # motion only, in these masks
        moving = scores.p_mov[:, :R] >= p.still_motion  # (C, R) motion at each race's position now
        for r, info in enumerate(races.info):
            if info.moved_t is None:
                info.moved_t = np.full(len(moving), -np.inf)
            info.moved_t[moving[:, r]] = t
        for c, f in enumerate(self.frames):
            if f is None or not f.ghosts:
                continue
            boxes = np.asarray(f.ghosts, float)  # (G, 4) x0, y0, x1, y1
            uv = self.rig.project_image(c, races.position)  # (R, 2)
            inside = ((uv[:, None] >= boxes[None, :, :2]) & (uv[:, None] < boxes[None, :, 2:])).all(axis=2).any(axis=1)
            for r in np.flatnonzero(inside & ~moving[c]):
                if t - races.info[r].moved_t[c] <= p.ghost_window_s:
                    races.info[r].ghost_seen[c] = t
        if not watched or self._hold:
            return []
        active = self.fitness.active
        need = max(1, min(p.min_views, int(active.sum())))
        doomed = np.zeros(R, bool)
        for r, info in enumerate(races.info):
            info.ghost_seen = {c: s for c, s in info.ghost_seen.items() if t - s <= p.ghost_window_s}
            doomed[r] = not info.travelled and sum(bool(active[c]) for c in info.ghost_seen) >= need
        if not doomed.any():
            return []
        on = self.fitness.explorer_fitness(scores, slice(R, None)).reshape(R, M) >= p.birth_threshold  # (R, M)
        # someone another published race follows (that stays) needs no ghost race to follow them
        others = np.flatnonzero(~doomed & np.array([info.confirmed for info in races.info], bool))
        if len(others):
            d = races.pop[:, :, None, :2] - races.position[others][None, None, :, :2]  # (R, M, O, 2)
            on &= ~((d * d).sum(axis=3) < p.cover_radius_m ** 2).any(axis=2)
        keep = ~doomed | on.any(axis=1)
        return [] if keep.all() else self._remove(t, keep)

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
        # a body lying on the floor is up to 2 m long: two low races that close, their tops within rival_above_m, are one
        # person (not someone on the floor beside a bed or a sofa where someone lies)
        low = np.array([r.lying or (r.top is not None and r.top < p.body.lying_top_m) for r in races.info])
        top = np.array([np.nan if r.top is None else r.top for r in races.info])
        rise = top[None, :] - top[:, None]  # (i, j): j's top over i's
        level = np.abs(rise) < p.body.rival_above_m
        near = d < np.where(low[:, None] & low[None, :] & level, p.lying_merge_radius_m, p.merge_radius_m)
        close = {(ids[i], ids[j]) for i, j in zip(*np.nonzero(np.triu(near, 1)))}
        self._close_since = {k: self._close_since.get(k, t) for k in close}
        # a race inside the cells of a lying race's body, its top neither rival_above_m over the body's (someone
        # standing, sitting or kneeling beside it) nor merge_below_m under it (someone on the floor beside a body on a
        # sofa or a bed: never merged into it), is on that body: lying down on a high sofa, the race that followed the
        # person there had a top at the lying probe's limit, and a race born on the body found it (lie-sofa-high: two
        # tracks for 42 s). They are one person at once, and the older, who followed them there (their id, their
        # stature), stays
        b = p.body
        margin = b.probe_step_m / 2 + b.body_margin_m  # the body's box reaches this far beyond its cells
        box = np.array([r.body if r.body is not None else (np.inf, np.inf, -np.inf, -np.inf) for r in races.info], float)
        inside = ((pos[None, :, 0] >= box[:, None, 0] + margin) & (pos[None, :, 0] <= box[:, None, 2] - margin)
                  & (pos[None, :, 1] >= box[:, None, 1] + margin) & (pos[None, :, 1] <= box[:, None, 3] - margin))
        on_body = inside & (rise < b.rival_above_m) & (rise > -b.merge_below_m) & ~low[None, :]  # j on i's body, j not lying itself
        on_body = np.triu(on_body | on_body.T, 1)
        older = {(ids[i], ids[j]) for i, j in zip(*np.nonzero(on_body))}
        for k in older:
            self._close_since[k] = -np.inf
        # two races whose lying probes found the same body are one person now ...
        same: set[tuple[int, int]] = set()  # ... and the older one, who has been followed longer, stays
        for i, j in same_bodies(races.info, p.body):
            self._close_since[(ids[i], ids[j])] = -np.inf
            same.add((ids[i], ids[j]))
        # a published race stays over one that is not (a limb held unpublished: its person's track goes on); then the
        # race that has followed the person better (smoothed best fitness) stays; on a tie the older one
        rank = {r.id: (r.confirmed, r.quality) for r in races.info}
        into: dict[int, int] = {}  # dropped race -> the one it merges into
        for (a, b), since in self._close_since.items():
            if t - since >= p.merge_after_s:
                if (a, b) in same | older and rank[min(a, b)][0] >= rank[max(a, b)][0]:
                    gone, stays = max(a, b), min(a, b)
                else:
                    gone, stays = (a, b) if (*rank[a], -a) < (*rank[b], -b) else (b, a)
                into.setdefault(gone, stays)
        if not into:
            return []
        for gone in list(into):  # a chain (a into b, b into c): a goes on in c
            seen = {gone}
            while into[gone] in into and into[gone] not in seen:
                seen.add(into[gone])
                into[gone] = into[into[gone]]
        keep = np.array([r.id not in into for r in races.info])
        by_id = {r.id: r for r in races.info}
        for g, st in into.items():  # what tells the head end of a lying body goes on with it, and that it walked
            by_id[st].walked |= by_id[g].walked
            by_id[st].travelled |= by_id[g].travelled
            walks = [w for w in (by_id[st].walk_box, by_id[g].walk_box) if w is not None]  # and where either walked
            if walks:
                by_id[st].walk_box = np.concatenate([np.min([w[:2] for w in walks], axis=0), np.max([w[2:] for w in walks], axis=0)])
                by_id[st].walk_from = by_id[g].walk_from if by_id[st].walk_from is None else by_id[st].walk_from
            if by_id[st].sank and by_id[g].stature is not None and not by_id[g].sank:  # a stature from a walk goes on
                for name in ("stature", "stature_samples", "sank"):
                    setattr(by_id[st], name, getattr(by_id[g], name))
            # and that a body lying down was found (the lying probe's limit: not where, which end is the head, the one that
            # stays tells from its own probe)
            for group in (("head",), ("stood", "stood_t"), ("body_seen", "body_top")):
                if getattr(by_id[st], group[0]) is None and getattr(by_id[g], group[0]) is not None:
                    for name in group:
                        setattr(by_id[st], name, getattr(by_id[g], name))
        out = self._remove(t, keep)
        self._close_since = {k: v for k, v in self._close_since.items() if not (set(k) & set(into))}
        for tr in out:
            tr.merged_into = into[tr.id]
        return out

    def _claims(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Per camera, the image box each confirmed race's person occupies: (C, R', 4) with
        x0, y0, x1, y1 in ideal-image pixels, from a box of ``claim_radius_m`` around the race
        from the floor to its top, and the (R',) indices of those races; None without any."""
        races = self.races
        conf = [i for i, r in enumerate(races.info) if r.confirmed]
        if not conf:
            return None
        corners = self._columns(t, np.asarray(conf)).reshape(-1, 3)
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

    def _joined(self, points: np.ndarray) -> np.ndarray:
        """(N,) whether each point is part of the person of a confirmed race that walked: within ``limb_reach_m``
        (x-y) of the race, with the straight segment between them inside the visual hull (every
        camera that sees a sample of it, at least ``birth_min_cameras`` and 2, supports it with
        motion at ``view_support``).  Someone else stands apart: some view sees the gap.  With fewer
        cameras online than that, nothing is joined."""
        p, races = self.p, self.races
        out = np.zeros(len(points), bool)
        # not to a race that has not walked: it may stand on a ghost, and what the hull joins to it may be its person
        # getting up out of it (a restart while they lay in bed): in doubt, published
        conf = np.array([r.confirmed and r.walked for r in races.info], bool)
        need = max(2, p.birth_min_cameras)  # one view cannot see a gap in depth: in doubt, published
        if p.limb_reach_m <= 0 or not len(points) or not conf.any() or self.fitness.active.sum() < need:
            return out
        pos = races.positions()[conf]
        d = points[:, None, :2] - pos[None, :, :2]
        i, j = np.nonzero((d * d).sum(axis=2) < p.limb_reach_m ** 2)
        if not len(i):
            return out
        s = np.linspace(0.0, 1.0, p.limb_samples + 2)[1:-1]
        seg = points[i, None, :] + s[None, :, None] * (pos[j] - points[i])[:, None, :]  # (M, K, 3)
        sc = self.fitness.evaluate(seg.reshape(-1, 3))
        filled = (np.where(sc.seen, sc.p_mov, 1.0) >= p.view_support).all(axis=0) & (sc.seen.sum(axis=0) >= need)
        out[i[filled.reshape(len(i), -1).all(axis=1)]] = True
        return out

    # --------------------------------------------------------------- output
    def _track(self, r: RaceInfo, t: float, position: np.ndarray, velocity: np.ndarray, best: float) -> Track:
        x, y, z = self.body.point(r, position, velocity)
        vx, vy, vz = velocity
        return Track(r.id, float(x), float(y), float(z), float(vx), float(vy), float(vz), best,
                     hsv.display_colour(r.colour.boxes) if r.colour else "#808080", max(0.0, float(t - r.born)), list(r.cameras))

    def tracks(self) -> list[Track]:
        t = self._t_prev if self._t_prev is not None else 0.0
        races = self.races
        best = races.fit.max(axis=1) if len(races) else []
        return [self._track(r, t, races.position[i], races.velocity[i], float(best[i]))
                for i, r in enumerate(races.info) if r.confirmed and (r.unseen_since is None or t - r.unseen_since < self.p.unseen_publish_s)]

    def colour_models(self) -> list[ColourModel]:
        """The learned models, each with its person boxes; a confirmed race without a colour yet:
        a model with no boxes, only where the person is (so capture heals no start-up ghost there).
        ``still`` (outline ghosts may heal under it): the race has not walked; for a race without a
        colour, also one that walked only where it is (below)."""
        out = []
        speed = np.hypot(self.races.velocity[:, 0], self.races.velocity[:, 1])
        for r, v in zip(self.races.info, speed):
            if r.colour is not None:
                r.colour.person, r.colour.still, r.colour.travelled, r.colour.lying = r.person, not r.walked, r.travelled, r.lying
                out.append(r.colour)
            elif r.confirmed and r.person:
                # with no colours to name it by, a race that walked but did not travel, is not walking now and is not
                # lying is still for outline ghosts: one born on someone as they set off from where they stood through
                # a restart, which fell back onto their ghost, kept it from healing (stand-restart-go@5 seed 3: 17 s);
                # someone walking in is walking (outline healing under them, before they travelled, left a duplicate)
                still = not (r.walked and (r.travelled or r.lying or v >= self.p.body.walking_speed))
                out.append(ColourModel(r.id, [], {}, dict(r.person), still, r.travelled, r.lying))
        return out


def _inside(uv: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """(N,) bool: the image points ``uv`` (N, 2) inside ``box`` (x0, y0, x1, y1; NaN: not)."""
    return (uv[:, 0] >= box[0]) & (uv[:, 0] < box[2]) & (uv[:, 1] >= box[1]) & (uv[:, 1] < box[3])
