"""Motion detection: the paper's background model (eq. 3) and consecutive-frame differencing.

    backgrd(t) = alpha * backgrd(t - beta) + (1 - alpha) * frame(t)          (paper, eq. 3)

The background is blended with the current frame once every ``beta`` seconds (alpha = 0.2,
beta = 4 min in the paper); between updates it stays fixed.  A pixel is motion when its
value differs by more than ``diff_threshold`` on any colour channel (the largest of the B, G, R
differences; grey cameras: the grey level) from the background *or* from the previous frame.
Any channel rather than the grey level: a red shirt in front of a brown sofa has the sofa's
grey level but not its colour.
The union is cleaned of noise: a 3x3 opening drops isolated pixels and one-pixel lines, a 3x3
closing fills pinholes, and blobs under ``min_blob_px`` pixels go.

Two refinements of the paper, both measured in tests/capture/test_background.py:
- what moves at the instant of an update (every motion blob with frame-difference pixels)
  keeps its old background, so a person walking past at that moment is not stamped into it as
  a ghost; a person who sits still has no frame difference and *is* absorbed, as in the paper;
- ``protect`` (the pixels of tracked races, from capture's colour masks) keeps chosen pixels out
  of the update, so a person who sits still is not absorbed and leaves no ghost when they go;
  so do the motion pixels inside ``tracked`` (the person boxes of tracked races): colour covers
  only the clothes the race learned, and a sitter's head and trousers taken into the
  background would leave the tracker a shirt (the top 0.2 m low), a fallen person's legs a
  torso.  Off unless the caller passes them (``CaptureParams.protect_tracked``).

Still means no frame difference: a pixel is still once it has not differed from the previous frame
(its dilated neighbourhood) for a while; what judges ghosts looks only at still blobs.  A noisy
camera flips scattered pixels of the frame difference every frame, and with them nothing would ever
be still, so no ghost would heal (measured: with sensor noise of 6 grey levels the ghost of someone
who sat through a restart stayed for 28 s).  So when the sensor noise measured as the background is
learnt (from two bootstrap samples) would flip more than ``SPECK_RATE`` of a still room's pixels a
frame at the motion threshold, specks of the frame difference (a pixel fewer than
``SPECK_NEIGHBOURS`` of whose 8 neighbours differ too) do not count as motion; a one-pixel line (an
outline that moved by a pixel) still does.  A camera as quiet as the simulator's default (noise 2
against a threshold of 25) flips none, and nothing is left out.

Start-up: a background taken from the first frame would hold whoever is in view and show
their ghost until the first update, ``beta`` later.  So for the first ``bootstrap_s`` seconds
(and again after a lighting change) the model keeps ``BOOTSTRAP_SAMPLES`` evenly spaced frames
and then takes their per-pixel median as the background: someone who moves is in fewer than
half of them and drops out; someone who stays still the whole time is absorbed, as in the paper.

In the dark a person's contrast with the room falls with the light: with ``dark_level`` on
(opt-in), in a room darker than it the threshold scales down with the brightness, to no less
than ``noise_sigmas`` times the sensor noise, both measured when the background is learnt
(``_dark_threshold``).

Light that drifts slowly (clouds, a lamp warming up) is followed, not re-learnt: the frame's
per-channel gain against the background is the median ratio of the two over a sparse grid of
well-exposed pixels (``light_gain``: a person covers a minority of them; in the dark, where one
grey level is several per cent, nothing is followed), and a frame whose gain is off 1 by
more than ``follow_light`` (measured twice a second) is scaled back to the background's light (``Motion.image``) before
anything is compared with it; capture takes its colours from the scaled frame too, so the colour
models learnt under one light keep matching under the next. Without it a still person's
silhouette would be compared with a background brighter or darker than the room now is. The
paper's update blends the frame as it is (the background takes on the light that has come).

Lighting: when more than ``lighting_change_fraction`` of the pixels differ from the background,
or the mean brightness jumps by more than ``lighting_gain_change`` (lights on/off, auto
exposure), the frame is a lighting change: the background and the previous frame are re-learnt
from it at once and its motion mask is empty.  Motion is back to normal on the next frame.
A re-learnt background holds whoever stayed still while it was learnt (someone asleep when the
lights come on, someone standing in the dark): their ghost would show when they move off, until
the next update ``beta`` later.  So the backgrounds in use before the last ``LIBRARY_SIZE``
lighting changes are kept, each with what was behind its absorbed pixels put back (the best
known empty room).  Once the new one is learnt, the stored one of the closest brightness (the
lights back as they were; the most recent among equals) that predicts at least
``LIBRARY_MATCH`` of it after a per-channel gain is relit, and the pixels where it differs are
remembered with it as their earlier background, exactly like absorbed pixels: when the relit
background shows there again, still, the pixel gets it back.
"""
from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from services.common.colour import Box, apply_boxes, to_hsv
from services.common.config.capture import BOOTSTRAP_SAMPLES, CaptureParams

_KERNEL = np.ones((3, 3), np.uint8)
LIBRARY_SIZE = 4  # backgrounds kept from before lighting changes
ARRIVAL_EDGE_RATIO = 1.0  # someone came and stood still there (or stands there) when its outline is this much more an edge of the frame than of it
GHOST_MIN_OUTLINE_PX = 12  # a still blob's outline must be this long to be judged a ghost by it
COLOUR_RING_PX = 4  # colour ghosts: the room around a blob is this wide a ring of it
MAX_GHOST_BOXES = 32  # at most this many healed blobs are reported per frame (the largest)
COLOUR_GHOST_MAX_INSIDE = 0.5  # colour ghosts: a still blob this much inside the box of someone who went is them
LIBRARY_MATCH = 0.8  # share of the pixels a stored background must predict (after gain) to be used
LIGHT_GRID_STEP = 8  # follow_light measures the gain on every 8th pixel in each direction
LIGHT_EVERY_S = 0.5  # and again this often
LIGHT_MIN_LEVEL = 64  # from background pixels at least this bright (one grey level under 1.6 %)
LIGHT_MIN_SHARE = 0.25  # and only where at least this share of them are (not in the dark)
SPECK_NEIGHBOURS = 2  # a frame-difference pixel is motion when at least this many of its 8 neighbours differ too
SPECK_RATE = 1e-4  # specks are left out when the sensor noise flips more than this share of a still room's pixels a frame


@dataclass
class Motion:
    mask: np.ndarray  # (H, W) bool
    lighting_change: bool = False
    updated: bool = False  # the background was blended with this frame
    settling: bool = False  # the background is still being learned: the mask is empty, not "no motion"
    image: np.ndarray | None = None  # the frame as compared with the background (scaled to its light: follow_light)
    ghosts: list[tuple[int, int, int, int]] | None = None  # x0, y0, x1, y1 of the blobs healed as ghosts in this frame
    room_colours: list[int] | None = None  # indices into ``colours`` of the races whose colours are the room's on what would be a colour ghost
    walkers_named: list[int] | None = None  # indices into ``walkers`` of those whose colours are the room's on an outline ghost they keep


class MotionDetector(ABC):
    """Frames in, motion masks out."""

    @abstractmethod
    def apply(self, image: np.ndarray, t: float, protect: np.ndarray | None = None, tracked: np.ndarray | None = None,
              settled: np.ndarray | None = None, colours: list[tuple[list[Box], np.ndarray | None]] | None = None,
              walkers: list[tuple[list[Box], np.ndarray | None]] | None = None) -> Motion:
        """image: (H, W, 3) BGR or (H, W) grey uint8; t: seconds; protect: (H, W) bool pixels kept
        out of background updates; tracked: (H, W) bool where tracked people are (their ROIs),
        kept out of start-up ghost healing; settled: (H, W) bool where tracked people who have
        walked are, and nothing says their race is on a ghost (no outline ghost or ghost rest there,
        whatever its outline: their races are people); colours: per
        race that walked somewhere (``ColourModel.travelled``), its HSV boxes and (H, W) bool where it is (a still blob away from
        them that the background holds their colours in, and the frame does not, is their ghost); walkers: the same
        of each race that walked (``settled`` comes from their boxes), to name those that keep an outline ghost
        with the room's colours (``Motion.walkers_named``).

        Masks inside are uint8 0/1 so that the result can be viewed as bool without a copy.
        """

    @abstractmethod
    def reset(self) -> None:
        """Forget the background (the next frame starts a new one)."""

    @property
    def room_image(self) -> np.ndarray | None:
        """What the model holds of the room, uint8 like the frames; None: a detector that holds no image."""
        return None

    def look_again(self) -> None:
        """Look for ghosts on the next frame rather than at the next periodic check: the tracker answered a naming."""


class PaperBackground(MotionDetector):
    def __init__(self, params: CaptureParams):
        self.p = params
        self._background: np.ndarray | None = None  # uint8, like the frames
        self._bg_mean: float | None = None
        self.previous: np.ndarray | None = None
        self.last_update = 0.0
        self._samples: list[np.ndarray] | None = None
        self.threshold = params.diff_threshold  # in use: lower in the dark (``_dark_threshold``)
        self.specks = False  # whether specks of the frame difference are left out of motion (a noisy camera: SPECK_RATE)
        self._next_sample = 0.0
        self.updates = 0
        self.lighting_changes = 0
        self.ghosts_absorbed = 0
        self._last_moving: np.ndarray | None = None  # (H, W) float64: last time a pixel differed from the previous frame
        self._next_ghost_check = 0.0
        self._learned_ghosts: np.ndarray | None = None  # what differed from the background when it was learned
        # pixels absorbed early (ghost healing) and the background they had before: when that
        # shows again, still, the absorbed thing has gone and the pixel gets it back
        self._absorbed: np.ndarray | None = None
        self._prior: np.ndarray | None = None
        self._library: list[tuple[np.ndarray, float]] = []  # (empty-room background, mean level) before lighting changes, newest last
        self._after_change = False  # the background being learnt follows a lighting change
        self.priors_from_library = 0
        self.light_followed = 0  # frames scaled back to the background's light (follow_light)
        self._gain: np.ndarray | None = None
        self._gain_until = 0.0
        self._healed: list[tuple[int, int, int, int]] = []  # boxes of the ghost blobs healed in this frame
        self._ghost_at: np.ndarray | None = None  # (H, W) float64: when each pixel was last healed as a ghost (ghost_rest_s)
        self._room_colours: list[int] = []  # the races (indices into ``colours``) named in this frame (``_colour_ghosts``)
        self._walkers_named: list[int] = []  # ... and those (indices into ``walkers``) named by ``_name_walkers``

    @property
    def room_image(self) -> np.ndarray | None:
        return self._background

    @property
    def background(self) -> np.ndarray | None:
        return self._background

    @background.setter
    def background(self, value: np.ndarray | None) -> None:
        self._background, self._bg_mean = value, None  # the mean brightness is recomputed when needed
        self._gain = None  # and the light's gain against it (follow_light)

    def reset(self) -> None:
        self.background = self.previous = None
        self._absorbed = self._prior = self._ghost_at = None
        self._library = []

    def _relearn(self, image: np.ndarray, t: float) -> None:
        self._absorbed = self._prior = self._ghost_at = None
        self.background = image.copy()
        self.previous = image.copy()
        self.last_update = t
        self._samples = [image.copy()] if self.p.bootstrap_s > 0 else None
        self.threshold = self.p.diff_threshold
        self._next_sample = t + self.p.bootstrap_s / (BOOTSTRAP_SAMPLES - 1)

    def _bootstrap(self, image: np.ndarray, t: float, mask: np.ndarray, frame_moving: np.ndarray) -> None:
        """Collect samples; at the end the background is their per-pixel median (no one in it).

        Meanwhile each sample replaces the background wherever nothing moves right now, so the
        ghost of someone who was in the first frame lasts one sample period, not the whole bootstrap.
        """
        if t < self._next_sample:
            return
        self._samples.append(image.copy())
        new = image.copy()
        self._keep_moving(new, self.background, mask, frame_moving)
        self.background = new
        self._next_sample = t + self.p.bootstrap_s / (BOOTSTRAP_SAMPLES - 1)
        if len(self._samples) >= BOOTSTRAP_SAMPLES:
            self.threshold = self._dark_threshold(self._samples)
            self.specks = speck_rate(sensor_noise(self._samples), self.threshold, image.ndim == 3) > SPECK_RATE
            stack = np.stack(self._samples)
            median = np.partition(stack, BOOTSTRAP_SAMPLES // 2, axis=0)[BOOTSTRAP_SAMPLES // 2]
            arrived = self._still_arrivals(image, median, self._samples)
            shown = arrived if self.p.ghost_edge_ratio > 0 else np.zeros_like(arrived)  # outline ghosts: they show at once
            np.copyto(median, self._samples[0], where=shown[:, :, None] if median.ndim == 3 else shown)
            self.background = median
            # the others: what the first sample had behind them comes back once it shows again (they went)
            self._remember(arrived & ~shown, self._samples[0])
            self._samples = None
            self.last_update = t
            self._learned_ghosts = cv2.dilate(self._moving(image, self.background), _KERNEL, iterations=2).view(bool) & ~shown
            if self._after_change:
                self._after_change = False
                self._prior_from_library(image)

    def _dark_threshold(self, samples: list[np.ndarray]) -> int:
        """The motion threshold for this light: ``diff_threshold`` scaled down with the brightness
        under ``dark_level`` (someone's contrast with the room falls with the light), but never
        under ``noise_sigmas`` times the sensor noise (from the last two samples)."""
        if self.p.dark_level <= 0:  # off (the default)
            return self.p.diff_threshold
        level = float(np.mean(samples[-1]))
        if level >= self.p.dark_level:
            return self.p.diff_threshold
        scaled = self.p.diff_threshold * level / self.p.dark_level
        return int(round(min(self.p.diff_threshold, max(self.p.noise_sigmas * sensor_noise(samples), scaled))))

    def _still_arrivals(self, image: np.ndarray, median: np.ndarray, samples: list[np.ndarray]) -> np.ndarray:
        """(H, W) bool: what the bootstrap's median took in that is someone who came and stood still.

        The median of the samples holds whoever stood still for most of them, as if they were the
        room.  Where the median differs from the first sample and the frame still shows the
        median, either someone came and stays (the first sample shows the room) or someone stood
        there at first and went (the median shows the room).  The outline of each such region,
        whole, tells which (``_someone_there``: an edge of the frame, someone in front of the
        room; an edge of the first sample, the one who went).  Where the first two samples also
        agree (the room, steady, not someone passing), it is an arrival.  With outline ghosts on
        (``ghost_edge_ratio``) it gets the first sample at once and shows; with them off, the
        first sample is remembered there and comes back when it shows again
        (``_restore_absorbed``: the person went).  A wrong call shows a ghost, which heals as
        ghosts do.
        """
        first = samples[0]
        steady = 1 - self._moving(samples[1], first)
        came = self._moving(median, first) & self._moving(image, first) & (1 - self._moving(image, median))
        # the outline of the whole region that changed, not of its steady part: someone who came
        # is partly in the median (where they stood for most samples), and the fragments of them
        # that are steady have outlines inside them; the first sample of someone who went shows
        # them, and their whole region's outline is an edge of it, not of the frame
        return cv2.morphologyEx((_someone_there(came, image, first) & steady.view(bool)).view(np.uint8), cv2.MORPH_OPEN, _KERNEL).view(bool)

    def _prior_from_library(self, image: np.ndarray) -> None:
        """After a lighting change: what differs from the chosen relit earlier background is remembered with it.

        Someone who stood still while the new background was learnt is in it; the earlier room,
        relit, is behind them.  Told by their outline (an edge of the frame, not of the earlier
        room), they get the earlier room at once, and show; the rest waits until it shows again.
        """
        level = float(self.background.mean())
        best = None
        for k, (old, old_level) in enumerate(self._library):
            if old.shape != self.background.shape:
                continue
            predicted = relit(old, self.background)
            differs = self._moving(self.background, predicted).view(bool)
            if 1.0 - float(differs.mean()) < LIBRARY_MATCH:
                continue
            key = (round(abs(np.log(max(level, 1.0) / max(old_level, 1.0))) / 0.1), -k)  # closest light, then newest
            if best is None or key < best[0]:
                best = (key, predicted, differs)
        if best is not None:
            _, predicted, differs = best
            standing = np.zeros(differs.shape, bool)
            if self.p.ghost_edge_ratio > 0:
                standing = _someone_there(differs.view(np.uint8) & (1 - self._moving(image, self.background)), image, predicted)
                np.copyto(self.background, predicted, where=standing[:, :, None] if predicted.ndim == 3 else standing)
                if self._learned_ghosts is not None:
                    self._learned_ghosts &= ~standing
            self._remember(differs & ~standing, predicted)
            self.priors_from_library += 1

    def _empty_room(self) -> tuple[np.ndarray, float]:
        """The background with what was behind its absorbed pixels put back, and its mean level."""
        bg = self.background
        if self._absorbed is not None:
            bg = bg.copy()
            np.copyto(bg, self._prior, where=self._absorbed[:, :, None] if bg.ndim == 3 else self._absorbed)
        return bg, float(bg.mean())

    def _moving(self, image: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """(H, W) uint8 0/1: pixels whose largest channel difference exceeds the threshold."""
        d = cv2.absdiff(image, reference)
        if d.ndim == 3:
            b, g, r = cv2.split(d)
            d = cv2.max(cv2.max(b, g), r)
        return cv2.threshold(d, self.threshold, 1, cv2.THRESH_BINARY)[1]

    def _is_gain_jump(self, image: np.ndarray) -> bool:
        """The mean brightness jumped (lights on or off, auto exposure): a lighting change."""
        if self._bg_mean is None:
            self._bg_mean = sum(cv2.mean(self.background)[:3])
        now, before = sum(cv2.mean(image)[:3]), self._bg_mean  # sums over channels
        return abs(now - before) > self.p.lighting_gain_change * max(before, now, 16.0)

    def apply(self, image: np.ndarray, t: float, protect: np.ndarray | None = None, tracked: np.ndarray | None = None,
              settled: np.ndarray | None = None, colours: list[tuple[list[Box], np.ndarray | None]] | None = None,
              walkers: list[tuple[list[Box], np.ndarray | None]] | None = None) -> Motion:
        self._healed, self._room_colours, self._walkers_named = [], [], []
        if self.background is None or self.background.shape != image.shape:
            self._relearn(image, t)
            return Motion(np.zeros(image.shape[:2], bool))
        if self._is_gain_jump(image):
            return self._lighting_change(image, t)
        raw, image = image, self._follow_light(image, t)
        bg_moving = self._moving(image, self.background)
        if cv2.countNonZero(bg_moving) > self.p.lighting_change_fraction * bg_moving.size:
            return self._lighting_change(image, t)
        frame_moving = self._moving(image, self.previous)
        mask = cv2.bitwise_or(bg_moving, frame_moving)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _KERNEL)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _KERNEL)
        if self.p.min_blob_px > 9:  # the opening already removed anything smaller than 3x3
            mask = _drop_small_blobs(mask, self.p.min_blob_px)
        updated = False
        if self._last_moving is None or self._last_moving.shape != mask.shape:
            self._last_moving = np.full(mask.shape, t, np.float64)  # float64: epoch seconds (float32 steps by 128 s there)
        # what moved: the frame difference without its specks (sensor noise and JPEG artefacts flip a few scattered
        # pixels every frame; with them nothing under a noisy camera would ever be still and no ghost would heal)
        moved = _without_specks(frame_moving) if self.specks else frame_moving
        self._last_moving[cv2.dilate(moved, _KERNEL, iterations=2).view(bool)] = t
        if self._samples is not None:
            self._bootstrap(image, t, mask, frame_moving)
            if self._samples is not None:
                # until the background is learned, differences with it are start-up ghosts, not
                # people: publish nothing rather than phantoms (and say so)
                self.previous = image
                return Motion(np.zeros(image.shape[:2], bool), settling=True, image=image)
        elif t - self.last_update >= self.p.beta_s:
            if tracked is not None:  # the silhouettes of tracked people stay out of the update too
                tracked = np.asarray(tracked, dtype=bool) & mask.view(bool)
                protect = tracked if protect is None else (np.asarray(protect, dtype=bool) | tracked)
            self._update(raw, t, mask, frame_moving, protect)  # the room as it is lit now: the background follows the light
            updated = True
        elif (self.p.ghost_s > 0 or self.p.ghost_edge_ratio > 0 or self._learned_ghosts is not None
              or self._absorbed is not None or (colours and self.p.colour_ghost_ratio > 0)) and t >= self._next_ghost_check:
            self._next_ghost_check = t + 0.5
            changed = self._restore_absorbed(image, t)
            if self._absorb_ghosts(image, t, mask, protect, tracked, settled, colours, walkers) or changed:
                mask = cv2.bitwise_and(mask, self._moving(image, self.background))
        self.previous = image
        return Motion(mask.view(bool), updated=updated, image=image, ghosts=self._healed or None,
                      room_colours=self._room_colours or None, walkers_named=self._walkers_named or None)

    def look_again(self) -> None:
        self._next_ghost_check = -np.inf

    def _lighting_change(self, image: np.ndarray, t: float) -> Motion:
        self.lighting_changes += 1
        if self._samples is None:  # a learnt background, not one half-way through its bootstrap
            self._library = [*self._library[-(LIBRARY_SIZE - 1):], self._empty_room()]
        self._relearn(image, t)
        self._after_change = self._samples is not None
        return Motion(np.zeros(image.shape[:2], bool), lighting_change=True, image=image)

    def _follow_light(self, image: np.ndarray, t: float) -> np.ndarray:
        """``image`` scaled to the background's light when the light has drifted (``follow_light``).
        The gain is measured again every ``LIGHT_EVERY_S`` (light drifts slowly; a jump is a
        lighting change) and whenever the background has changed."""
        if self.p.follow_light <= 0:
            return image
        if self._gain is None or t >= self._gain_until:
            self._gain_until = t + LIGHT_EVERY_S
            lit = self.background[::LIGHT_GRID_STEP, ::LIGHT_GRID_STEP] >= LIGHT_MIN_LEVEL
            # in the dark one grey level is several per cent: no gain can be told from noise there
            self._gain = (light_gain(self.background, image, LIGHT_GRID_STEP, LIGHT_MIN_LEVEL) if lit.mean() >= LIGHT_MIN_SHARE
                          else np.ones(image.shape[2] if image.ndim == 3 else 1, np.float32))
        if float(np.max(np.abs(self._gain - 1.0))) <= self.p.follow_light:
            return image
        self.light_followed += 1
        return scaled(image, 1.0 / self._gain)

    def _update(self, image: np.ndarray, t: float, mask: np.ndarray, frame_moving: np.ndarray, protect: np.ndarray | None) -> None:
        """Eq. 3, except where things move right now (and where the caller protects)."""
        new = cv2.addWeighted(self.background, self.p.alpha, image, 1.0 - self.p.alpha, 0.0)
        self._keep_moving(new, self.background, mask, frame_moving, protect)
        # a still person (or their legs, where colour does not protect) taken into the background:
        # remembered, so that the floor behind them comes back as soon as they get up and go
        changed = new != self.background
        self._remember(mask.view(bool) & (changed.any(axis=2) if changed.ndim == 3 else changed), self.background)
        self.background = new
        self.last_update = t
        self.updates += 1

    def _remember(self, absorbed: np.ndarray, old: np.ndarray) -> None:
        """Note pixels about to be absorbed and the background they had (the first one, if absorbed again)."""
        if not absorbed.any():
            return
        if self._absorbed is None:
            self._absorbed, self._prior = np.zeros(absorbed.shape, bool), old.copy()
        first = absorbed & ~self._absorbed
        np.copyto(self._prior, old, where=first[:, :, None] if old.ndim == 3 else first)
        self._absorbed |= absorbed


    def _absorb_ghosts(self, image: np.ndarray, t: float, mask: np.ndarray, protect: np.ndarray | None,
                       tracked: np.ndarray | None = None, settled: np.ndarray | None = None,
                       colours: list[tuple[list[Box], np.ndarray | None]] | None = None,
                       walkers: list[tuple[list[Box], np.ndarray | None]] | None = None) -> bool:
        """Absorb the motion pixels that have not differed from the previous frame for ``ghost_s``
        (except protected pixels).  Per pixel, not per blob: a ghost touching a person who walks
        past heals all the same, and every pixel of a walking person changes within a second."""
        still = mask.view(bool) & (self._last_moving < t - self.p.ghost_s) if self.p.ghost_s > 0 else np.zeros(mask.shape, bool)
        if self._learned_ghosts is not None and self.p.learned_ghost_s > 0:
            # what already differed from the background when it was just learned (someone near a
            # camera while it learned) heals after 1 s of stillness; new still people do not, nor
            # does anything where a tracked person is (someone who walked in and stands still)
            if t - self.last_update < 10.0:
                start_up = mask.view(bool) & self._learned_ghosts & (self._last_moving < t - self.p.learned_ghost_s)
                if tracked is not None:
                    start_up &= ~np.asarray(tracked, dtype=bool)
                if start_up.any() and self.p.ghost_edge_ratio > 0:  # nor someone standing there, told by their outline
                    start_up &= ~_outline_wins(start_up.view(np.uint8), image, self.background, ARRIVAL_EDGE_RATIO)
                still |= start_up
            else:
                self._learned_ghosts = None
        if protect is not None:
            still &= ~np.asarray(protect, dtype=bool)
        outline = self._outline_ghosts(image, t, mask)
        rests = self._ghost_rests(image, t, mask)
        ghosts = outline | rests
        hsv = functools.cache(lambda: to_hsv(image))  # the frame in HSV, converted once for both (when either needs it)
        if settled is not None:  # where someone who walked there is, it is them (partly like the room, not their ghost)
            settled = np.asarray(settled, dtype=bool)
            if walkers and image.ndim == 3 and (outline & settled).any():
                self._walkers_named = self._name_walkers(hsv, mask, outline, settled, walkers)
            ghosts &= ~settled
        ghosts |= self._colour_ghosts(image, hsv, t, mask, colours)
        if not (still.any() or ghosts.any()):
            return False
        if ghosts.any():  # told to the tracker (the largest few): a race that stood on them stood on no one
            if self._ghost_at is None or self._ghost_at.shape != ghosts.shape:
                self._ghost_at = np.full(ghosts.shape, -np.inf)
            self._ghost_at[ghosts & ~rests] = t  # a rest is no ghost to heal more rests of: they do not chain
            n, _, stats, _ = cv2.connectedComponentsWithStats(ghosts.view(np.uint8), connectivity=8)
            largest = stats[1:][np.argsort(-stats[1:, cv2.CC_STAT_AREA], kind="stable")[:MAX_GHOST_BOXES]]
            self._healed = [(int(x), int(y), int(x + w), int(y + h)) for x, y, w, h, _ in largest]
        bg = self.background.copy()
        self._remember(still & ~ghosts, bg)
        if ghosts.any() and self._absorbed is not None:  # what a ghost showed is no one's earlier background
            self._absorbed &= ~ghosts
        still |= ghosts
        np.copyto(bg, image, where=still[:, :, None] if bg.ndim == 3 else still)
        self.background = bg
        self.ghosts_absorbed += 1
        return True

    def _still_blobs(self, t: float, mask: np.ndarray) -> np.ndarray:
        """(H, W) uint8 0/1: the motion pixels with no frame difference for ``learned_ghost_s`` (at least 1 s),
        where outline and colour ghosts are looked for."""
        return (mask.view(bool) & (self._last_moving < t - max(self.p.learned_ghost_s, 1.0))).view(np.uint8)

    def _outline_ghosts(self, image: np.ndarray, t: float, mask: np.ndarray) -> np.ndarray:
        """(H, W) bool: the still motion blobs that are ghosts, told by their outline.

        Where a person stands, their outline is an edge of the frame (them against the room)
        and not of the background (the room alone); where the background holds someone who has
        gone, it is the other way round.  A blob still for ``learned_ghost_s`` (at least 1 s)
        whose outline is ``ghost_edge_ratio`` times more an edge of the background than of the
        frame is a ghost, even where a race that has not walked protects it (born on the ghost):
        the start-up background that took in someone standing still, or the one re-learnt when
        the lights came on.  Not where a race that walked is (``settled``): a still person's
        blob may end inside them, where their clothes match the room, and its outline is then an
        edge of a textured background, not of the frame.  The outline is taken where the blob
        meets the room, not where it meets something that moves.
        """
        if self.p.ghost_edge_ratio <= 0:
            return np.zeros(mask.shape, bool)
        still = self._still_blobs(t, mask)
        return _outline_wins(still, self.background, image, self.p.ghost_edge_ratio, beside=mask & (1 - still))

    def _ghost_rests(self, image: np.ndarray, t: float, mask: np.ndarray) -> np.ndarray:
        """(H, W) bool: the still motion blobs that are the rest of a ghost healed in the last ``ghost_rest_s``.

        A ghost heals in pieces: the pixels its person covered last, as they went, stop changing
        last, and the piece they leave has lost the part of its outline that ran along what healed
        (the room there now, in the background and the frame alike): a standing person's ghost in
        front of a striped wall healed but for the strip they walked off through, whose outline
        was 1.7 times more an edge of the background than of the frame, short of
        ``ghost_edge_ratio``, and the race on what the views left of it sank to 0.3 m (a false fall).
        A still blob within 2 px of what was healed as a ghost in that time, and no larger than what
        healed there (the piece left, not a person beside a piece of them taken for a ghost), is
        judged on the rest of its outline, and is the rest of the ghost when that is more an edge of
        the background than of the frame (``ARRIVAL_EDGE_RATIO``, the even split that tells someone
        standing there: their outline is an edge of the frame).  Rests are not ghosts that more
        rests are looked for beside: they do not chain.
        """
        if self.p.ghost_rest_s <= 0 or self.p.ghost_edge_ratio <= 0 or self._ghost_at is None:
            return np.zeros(mask.shape, bool)
        recent = (self._ghost_at >= t - self.p.ghost_rest_s).view(np.uint8)
        if not recent.any():
            return np.zeros(mask.shape, bool)
        still = self._still_blobs(t, mask)
        n, labels = cv2.connectedComponents(still, connectivity=8)
        near = cv2.dilate(recent, _KERNEL, iterations=2)
        m, healed, stats, _ = cv2.connectedComponentsWithStats(near, connectivity=8)
        both = near.view(bool) & still.view(bool)
        if n <= 1 or not both.any():
            return np.zeros(mask.shape, bool)
        # each still blob against the healed pieces it touches: (blob, piece) pairs, the pieces' areas summed per blob
        pairs = np.unique(labels[both].astype(np.int64) * m + healed[both])
        blob, piece = pairs // m, pairs % m
        area = np.bincount(blob, weights=stats[piece, cv2.CC_STAT_AREA], minlength=n)
        size = np.bincount(labels.ravel(), minlength=n)
        ok = (area > 0) & (size <= area)
        ok[0] = False
        if not ok.any():
            return np.zeros(mask.shape, bool)
        rests = ok[labels].view(np.uint8)
        return _outline_wins(rests, self.background, image, ARRIVAL_EDGE_RATIO, beside=(mask & (1 - still)) | recent)

    def _colour_ghosts(self, image: np.ndarray, hsv: Callable[[], np.ndarray], t: float, mask: np.ndarray,
                       colours: list[tuple[list[Box], np.ndarray | None]] | None) -> np.ndarray:
        """(H, W) bool: the still motion blobs that are ghosts, told by the colours of the people who went.

        A person who stood or sat still while the background was learnt is in it; when they go,
        their race follows them and the background still holds them where they were.  There,
        the background's pixels match their colour model and the frame's (the armchair, the
        floor) do not, nor does the room around the blob: a blob still for ``learned_ghost_s``
        (at least 1 s), at least ``colour_ghost_share`` of whose background pixels match the model
        of a race that walked somewhere, ``colour_ghost_ratio`` times more than its frame pixels and
        its ring of room match any such race's, and on which none of them is (half of it in their
        box, or their colours showing on it inside their box: ``GHOST_MIN_OUTLINE_PX``), is a ghost,
        under any race, and heals.  A
        person standing in front of it shows their colours in the frame; a room of their colours
        shows them around it too; and where a person who went somewhere is, a still blob is them,
        whatever the background holds (bob's legs before a sofa of his shirt's green; someone lying
        on a dark rug the colour of a visitor's trousers; someone who fell against the ghost of
        someone of their colours: one blob, mostly the ghost, that shows their colours in their box).
        Where a blob would be R's ghost by R's colours alone but for races on it whose colours are the
        room's around it (``colour_ghost_share`` of the ring, at least half their share of the blob)
        and inside whose box it is R's ghost by the same measure (the background holds R's colours on
        ``colour_ghost_share`` of it there), nothing heals and those races (their colours on
        ``colour_ghost_share`` of the blob) are noted (``_room_colours``): a race born on the ghost as it
        appeared learnt the room there (the sofa where someone lay), but so looks someone of the sofa's
        colours lying over a cushion of another's; the tracker tells them by where they walked.
        """
        if not colours or self.p.colour_ghost_ratio <= 0 or image.ndim != 3:
            return np.zeros(mask.shape, bool)
        still = self._still_blobs(t, mask)
        n, labels = cv2.connectedComponents(still, connectivity=8)
        if n <= 1:
            return np.zeros(mask.shape, bool)
        bg_hsv = to_hsv(self.background)
        ring, area, around = _rings(labels, n, mask)
        on, around_, here, shown_px = _race_shares(labels, n, ring, area, around, hsv(), colours)
        K = len(colours)  # at most max_races models
        held = np.zeros((K, n))
        held_px = []  # where the background holds each one's colours
        in_frame = np.zeros(mask.shape, bool)  # where the frame shows any of them
        for k, (boxes, where) in enumerate(colours):
            in_frame |= shown_px[k]
            held_px.append(apply_boxes(bg_hsv, boxes))
            held[k] = np.bincount(labels[held_px[k]], minlength=n) / area
        shown = np.maximum(on, around_)
        # the rule that heals: a blob none of them is on, whose background holds someone's colours more than
        # the frame and the room around it show anyone's (every model, the room's too)
        union = np.maximum(np.bincount(labels[in_frame], minlength=n) / area, np.bincount(ring[in_frame], minlength=n) / around)
        wins = ((held.max(axis=0) >= self.p.colour_ghost_share) & (held.max(axis=0) >= self.p.colour_ghost_ratio * union)
                & ~here.any(axis=0) & (area >= GHOST_MIN_OUTLINE_PX))
        wins[0] = False
        # and the races that alone keep a blob from being R's ghost with colours that are the room's around it,
        # their box holding R's ghost: named, not overruled (the tracker judges by where they walked)
        room = self._rooms(on, around_)  # their colours are the room's around it
        others = np.where(room, 0.0, shown).max(axis=0)  # what the frame shows of anyone's colours but the room's
        ghost_of = (held >= self.p.colour_ghost_share) & (held >= self.p.colour_ghost_ratio * np.maximum(shown, others)) & ~here
        on_ghost = np.zeros((K, n), bool)
        for x in np.flatnonzero((here & room).any(axis=1)):
            where = colours[x][1]
            inside = np.maximum(np.bincount(labels[where], minlength=n), 1)
            for r in np.flatnonzero(ghost_of.any(axis=1)):
                if r != x:
                    on_ghost[x] |= ghost_of[r] & (np.bincount(labels[held_px[r] & where], minlength=n) / inside >= self.p.colour_ghost_share)
        only = ghost_of.any(axis=0) & ~(here & ~(room & on_ghost)).any(axis=0) & ~wins & (area >= GHOST_MIN_OUTLINE_PX)
        only[0] = False
        if self.p.colour_ghost_share > 0:  # a share of 0 would name races whatever their colours
            self._room_colours = np.flatnonzero((here & room & on_ghost & (on >= self.p.colour_ghost_share) & only).any(axis=1)).tolist()
        return wins[labels]

    def _rooms(self, on: np.ndarray, around: np.ndarray) -> np.ndarray:
        """(K, n) bool: the races whose colours are the room's around each blob: they show on
        ``colour_ghost_share`` of its ring of room, and there at least half as much as on the blob."""
        return (around >= self.p.colour_ghost_share) & (around * 2 >= on)

    def _name_walkers(self, hsv: Callable[[], np.ndarray], mask: np.ndarray, outline: np.ndarray, settled: np.ndarray,
                      walkers: list[tuple[list[Box], np.ndarray | None]]) -> list[int]:
        """The races that walked (indices into ``walkers``) named for keeping an outline ghost with the room's colours.

        An outline ghost (``_outline_ghosts``) that reaches into where someone who walked is (``settled``) does
        not heal: a still person's blob may end inside them where their clothes match the room.  Where a race
        that walked is on such a blob (``_race_shares``: ``here``) with colours that show on
        ``colour_ghost_share`` of it and are the room's around it (``_rooms``), nothing in the frame tells it
        from the room: a race born on a ghost as it appeared learnt the room there (the sofa where someone
        lay), and sliding along the ghost as it grew counted as a walk.  It is named, nothing heals for it
        here; the tracker judges by where it walked (everywhere it has been since its walk began inside its
        box in two naming views: the ghost's; someone who walked in from elsewhere, or who lies on the floor,
        is not believed) and, where it believes it, drops the walk, and the ghost heals when capture looks
        again (the next frame once that answer is back)."""
        if self.p.colour_ghost_share <= 0:  # a share of 0 would name any race that walked, whatever its colours
            return []
        n, labels = cv2.connectedComponents(outline.view(np.uint8), connectivity=8)
        if n <= 1:
            return []
        touches = np.zeros(n, bool)
        touches[np.unique(labels[outline & settled])] = True
        touches[0] = False
        ring, area, around = _rings(labels, n, mask)
        on, around_, here, _ = _race_shares(labels, n, ring, area, around, hsv(), walkers)
        named = here & self._rooms(on, around_) & (on >= self.p.colour_ghost_share) & touches
        return np.flatnonzero(named.any(axis=1)).tolist()

    def _restore_absorbed(self, image: np.ndarray, t: float) -> bool:
        """Absorbed pixels whose earlier background shows again, unchanged for the ghost time, get it back.

        Healing a ghost takes into the background whatever is still in it, and that may be a
        person: someone standing still where a start-up ghost was, or the legs of someone who
        fell there.  When they go, the floor or wall behind them (the earlier background) shows
        again; without this they would leave a ghost of their own until the next beta update.
        """
        if self._absorbed is None:
            return False
        wait = max(self.p.learned_ghost_s, self.p.ghost_s, 1.0)
        back = self._absorbed & ~self._moving(image, self._prior).view(bool) & (self._last_moving < t - wait)
        if not back.any():
            return False
        bg = self.background.copy()
        np.copyto(bg, self._prior, where=back[:, :, None] if bg.ndim == 3 else back)
        self.background = bg
        self._absorbed &= ~back
        if not self._absorbed.any():
            self._absorbed = self._prior = None
        return True

    @staticmethod
    def _keep_moving(target: np.ndarray, old: np.ndarray, mask: np.ndarray, frame_moving: np.ndarray,
                     protect: np.ndarray | None = None) -> None:
        """Put ``old`` back into ``target`` over everything that moves right now, or that the caller protects.

        "Moves" is every blob of the motion mask that has frame-difference pixels, whole: a
        walking person's uniform shirt differs from the previous frame only at its edges, and
        stamping its inside into the background would leave a ghost.  A blob without any frame
        difference (someone still, or the ghost of someone gone) is not kept.
        """
        keep = cv2.dilate(frame_moving, _KERNEL, iterations=2)  # 0/1
        n, labels = cv2.connectedComponents(mask, connectivity=8)
        if n > 1:
            hit = np.bincount(labels[frame_moving.view(bool)], minlength=n) > 0
            hit[0] = False
            keep |= hit[labels].view(np.uint8)
        if protect is not None:
            keep |= np.asarray(protect, dtype=bool).view(np.uint8)
        where = keep.view(bool)
        np.copyto(target, old, where=where[:, :, None] if target.ndim == 3 else where)


def light_gain(old: np.ndarray, new: np.ndarray, step: int = 1, min_level: float = 16.0) -> np.ndarray:
    """The per-channel gain that best maps ``old`` onto ``new``: the median ratio of the pixels
    exposed in both (at least ``min_level`` in ``old``, unsaturated in ``new``; every ``step``-th
    pixel in each direction); one value for a grey image."""
    o = old[::step, ::step].reshape(-1, old.shape[2] if old.ndim == 3 else 1).astype(np.float32)
    n = new[::step, ::step].reshape(o.shape).astype(np.float32)
    ok = (o >= min_level) & (n < 250.0)
    gain = np.ones(o.shape[1], np.float32)
    for c in range(o.shape[1]):  # the colour channels, not pixels
        if ok[:, c].any():
            gain[c] = np.median(n[ok[:, c], c] / o[ok[:, c], c])
    return gain


def scaled(image: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """``image`` times a per-channel gain (one value for a grey image), rounded and saturated to uint8."""
    if image.ndim == 3:
        return cv2.transform(image, np.diag(np.asarray(gain, np.float32)))
    return cv2.convertScaleAbs(image, alpha=float(gain[0]))


def relit(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """``old`` under the light of ``new``: a background seen before under light that has changed by a factor."""
    return scaled(old, light_gain(old, new))


def _someone_there(candidates: np.ndarray, image: np.ndarray, room: np.ndarray) -> np.ndarray:
    """(H, W) bool: the blobs of ``candidates`` (uint8 0/1, opened first) that are someone in
    ``image`` in front of ``room``: their outline is more an edge of the frame (them against the
    room) than of the room behind them (``ARRIVAL_EDGE_RATIO``)."""
    return _outline_wins(cv2.morphologyEx(candidates, cv2.MORPH_OPEN, _KERNEL), image, room, ARRIVAL_EDGE_RATIO)


def _outline_wins(blobs: np.ndarray, image: np.ndarray, other: np.ndarray, ratio: float, beside: np.ndarray | None = None) -> np.ndarray:
    """(H, W) bool: the blobs of ``blobs`` (uint8 0/1) whose outline is ``ratio`` times more an
    edge of ``image`` than of ``other`` (summed over the outline, at least
    ``GHOST_MIN_OUTLINE_PX`` long; not where a blob touches the image border or ``beside``)."""
    n, labels = cv2.connectedComponents(blobs, connectivity=8)
    if n <= 1:
        return np.zeros(blobs.shape, bool)
    outline = blobs.view(bool) & ~cv2.erode(blobs, _KERNEL, borderType=cv2.BORDER_REPLICATE).view(bool)
    if beside is not None:
        outline &= ~cv2.dilate(beside, _KERNEL, iterations=2).view(bool)
    lab = labels[outline]
    counts = np.bincount(lab, minlength=n)
    in_image = np.bincount(lab, weights=_edges(image)[outline], minlength=n)
    in_other = np.bincount(lab, weights=_edges(other)[outline], minlength=n)
    wins = (counts >= GHOST_MIN_OUTLINE_PX) & (in_image > ratio * in_other)
    wins[0] = False
    return wins[labels]


def _rings(labels: np.ndarray, n: int, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The room around each of the ``n`` labelled blobs: (H, W) int32 labels of a ``COLOUR_RING_PX`` ring
    of each (not what moves, nor other blobs), and each blob's and ring's area (at least 1)."""
    # float32 holds every label exactly (uint16 would wrap past 65535 blobs at a large resolution)
    ring = cv2.dilate(labels.astype(np.float32), _KERNEL, iterations=COLOUR_RING_PX).astype(np.int32)
    ring[mask.view(bool)] = 0
    area = np.maximum(np.bincount(labels.ravel(), minlength=n), 1).astype(float)
    around = np.maximum(np.bincount(ring.ravel(), minlength=n), 1).astype(float)
    return ring, area, around


def _race_shares(labels: np.ndarray, n: int, ring: np.ndarray, area: np.ndarray, around: np.ndarray, frame_hsv: np.ndarray,
                 races: list[tuple[list[Box], np.ndarray | None]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]:
    """Per race (its HSV boxes, where it is) and blob: the share of the blob (``on``) and of its ring of
    room (``around``) the frame shows the race's colours on, whether the blob is ``here`` (half of it in
    the race's box, or ``GHOST_MIN_OUTLINE_PX`` of its colours showing on it there), and per race the
    (H, W) bool pixels that show its colours."""
    K = len(races)
    on, around_ = np.zeros((K, n)), np.zeros((K, n))
    here = np.zeros((K, n), bool)
    shown = []
    for k, (boxes, where) in enumerate(races):
        matches = apply_boxes(frame_hsv, boxes)
        shown.append(matches)
        on[k] = np.bincount(labels[matches], minlength=n) / area
        around_[k] = np.bincount(ring[matches], minlength=n) / around
        if where is not None:
            here[k] = ((np.bincount(labels[where], minlength=n) / area >= COLOUR_GHOST_MAX_INSIDE)
                       | (np.bincount(labels[matches & where], minlength=n) >= GHOST_MIN_OUTLINE_PX))
    return on, around_, here, shown


def _edges(image: np.ndarray) -> np.ndarray:
    """(H, W) float32 edge strength: the largest |dx| + |dy| (Sobel) over the channels, taken
    over a 3x3 neighbourhood (a mask's outline may sit a pixel off the edge that made it)."""
    f = image.astype(np.float32)
    e = np.abs(cv2.Sobel(f, cv2.CV_32F, 1, 0)) + np.abs(cv2.Sobel(f, cv2.CV_32F, 0, 1))
    if e.ndim == 3:
        e = e.max(axis=2)
    return cv2.dilate(e, _KERNEL)


def sensor_noise(samples: list[np.ndarray]) -> float:
    """The sensor noise (standard deviation, grey levels) from the last two of ``samples``: the median |a - b| of
    two noisy frames is 0.954 sigma (+ 0.5 for the rounding); the few pixels where someone moved do not move it."""
    return float(np.median(cv2.absdiff(samples[-1], samples[-2]))) / 0.954 + 0.5


def speck_rate(sigma: float, threshold: float, colour: bool = True) -> float:
    """The share of a still room's pixels whose frame difference the noise ``sigma`` takes over ``threshold`` in a
    frame: |a - b| of two frames has a deviation of sigma * sqrt(2), on any of 3 channels (colour) or one."""
    return (3 if colour else 1) * math.erfc(threshold / (2.0 * max(sigma, 1e-6)))


def _without_specks(moving: np.ndarray) -> np.ndarray:
    """(H, W) uint8 0/1: the pixels of ``moving`` (uint8 0/1) at least ``SPECK_NEIGHBOURS`` of whose 8 neighbours
    are set too (a 3x3 count, not connected components: this runs on every frame)."""
    count = cv2.boxFilter(moving, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    return cv2.bitwise_and(moving, (count > SPECK_NEIGHBOURS).view(np.uint8))


def _drop_small_blobs(mask: np.ndarray, min_px: int) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    small = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] < min_px)
    small = small[small > 0]
    if small.size == 0:
        return mask
    lut = np.ones(n, np.uint8)
    lut[0] = 0
    lut[small] = 0
    return lut[labels]
