"""The capture core: one camera frame in, a :class:`MaskFrame` out.  Pure: no I/O, clock passed in.

    frame (any size, BGR or grey) -> resize to the processing resolution -> grey
        -> motion (background eq. 3 + frame difference, noise clean-up, lighting changes)
        -> HSV -> cell histograms of the motion pixels (colour learning)
        -> per race: binary colour mask (its HSV boxes, inside its ROI) + ROI histogram

The frame itself never leaves this object, and no reference to it is kept beyond the grey
previous frame and background the motion model needs (both stay in this process).

Greyscale and IR cameras (``colour=False``, or a colour camera that switched to its IR night
mode and sends B = G = R): motion only.  No cell histograms and no colour masks, the frame is
flagged ``greyscale`` and the tracker falls back to motion fitness for that camera.  An
intensity-only model would match most of a dark room at night and carry little identity, so
none is made.
"""
from __future__ import annotations

import logging

import cv2
import numpy as np

from services.common.colour import apply_boxes, cell_histograms_of, check_boxes, hsv_hist, to_hsv
from services.common.config.capture import CaptureParams
from services.common.schema import HIST_LEN, ColourModel, MaskFrame

from .background import GHOST_MIN_OUTLINE_PX, Motion, MotionDetector, PaperBackground

log = logging.getLogger(__name__)

GREY_SPREAD = 3.0  # mean |B-G| + |G-R| below this (0..510): the camera delivers grey frames


def _clipped(box, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """An image box (x0, y0, x1, y1) as ints inside an (H, W) frame (empty when x1 <= x0 or y1 <= y0)."""
    h, w = shape
    return max(0, int(box[0])), max(0, int(box[1])), min(w, int(box[2])), min(h, int(box[3]))


class FrameError(ValueError):
    """A frame the core cannot read (wrong type, shape or size)."""


class CaptureCore:
    def __init__(self, params: CaptureParams, camera_id: str, resolution: tuple[int, int] = (320, 240),
                 fps: float = 15.0, colour: bool = True, detector: MotionDetector | None = None):
        width, height = int(resolution[0]), int(resolution[1])
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise ValueError(f"camera {camera_id}: processing resolution {width}x{height} is outside 16..4096")
        if fps <= 0:
            raise ValueError(f"camera {camera_id}: fps must be positive, got {fps}")
        self.params = params
        self.camera = camera_id
        self.resolution = (width, height)
        self.fps = float(fps)
        self.colour = colour
        self.motion = detector or PaperBackground(params)
        self.source_size: tuple[int, int] | None = None
        self.rejected_models: dict[int, str] = {}  # race -> why its model was not applied (last frame)
        self._protect: np.ndarray | None = None  # tracked-race pixels of the last frame
        self._tracked: np.ndarray | None = None  # the tracked races' (widened) ROIs in the last frame
        self._settled: np.ndarray | None = None  # ... those of the races that have walked (people, not ghosts)
        self._went: list | None = None  # the HSV boxes of the races that walked somewhere (travelled), and where they are ...
        self._went_ids: list[int] = []  # ... and their races
        self._walkers: list | None = None  # the same of the races that walked (settled comes from their boxes) ...
        self._walker_ids: list[int] = []  # ... and their races
        self._asked: set[int] = set()  # the races named in the last masks (``room_colours``), until the tracker answers
        self.learning_since: float | None = None  # since when (the background model's time) its background is being learnt, None: learnt ...
        self._learnt_at: float | None = None  # ... and since when it has been learnt again (learn_steady_s)
        self._learning_t: float | None = None  # the background model's time of the last frame it learnt from

    # ----------------------------------------------------------------- input
    def _prepare(self, frame: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """-> (BGR, None) or (None, grey) at the processing resolution."""
        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8:
            raise FrameError(f"camera {self.camera}: expected a uint8 image, got {type(frame).__name__} "
                             f"{getattr(frame, 'dtype', '')}")
        if frame.ndim == 3 and frame.shape[2] == 1:
            frame = frame[:, :, 0]
        if frame.ndim not in (2, 3) or (frame.ndim == 3 and frame.shape[2] not in (3, 4)) or min(frame.shape[:2]) < 2:
            raise FrameError(f"camera {self.camera}: expected an (H, W), (H, W, 3) or (H, W, 4) image, got shape {frame.shape}")
        h, w = frame.shape[:2]
        self.source_size = (w, h)
        if (w, h) != self.resolution:
            interp = cv2.INTER_AREA if w > self.resolution[0] else cv2.INTER_LINEAR
            frame = cv2.resize(frame, self.resolution, interpolation=interp)
        if frame.ndim == 2:
            return None, frame
        if frame.shape[2] == 4:
            frame = cv2.cvtColor(frame, cv2.COLOR_BGRA2BGR)
        return frame, None

    @property
    def aspect_mismatch(self) -> bool:
        """The source's aspect ratio differs from the processing resolution's (calibration would not fit)."""
        if self.source_size is None:
            return False
        sw, sh = self.source_size
        w, h = self.resolution
        return abs(sw * h - sh * w) > 0.02 * sw * h

    @staticmethod
    def _is_grey(bgr: np.ndarray) -> bool:
        sample = bgr[::8, ::8].astype(np.int16)
        spread = np.abs(sample[..., 0] - sample[..., 1]).mean() + np.abs(sample[..., 1] - sample[..., 2]).mean()
        return bool(spread < GREY_SPREAD)

    # --------------------------------------------------------------- process
    def update(self, frame_bgr: np.ndarray, t: float) -> None:
        """Run the background model only (nobody subscribes to the masks, or they are not published: skip the rest);
        ``t`` on the background model's clock (``process``'s ``steady``)."""
        bgr, grey = self._prepare(frame_bgr)
        self._learning(self.motion.apply(grey if bgr is None else bgr, t, None), t)

    def learning_for(self, t: float) -> float:
        """How long (at ``t``, the background model's clock) the background has been being learnt, counting the
        spells between re-learnings shorter than ``learn_steady_s``; 0 when it is learnt."""
        return 0.0 if self.learning_since is None else max(0.0, t - self.learning_since)

    def _learning(self, motion: Motion, t: float) -> None:
        gap = 0.0 if self._learning_t is None else t - self._learning_t - 1.0 / self.fps
        if gap > self.params.stall_timeout_s:  # no frames for a while (the camera was away, its watchdog said so): the gap
            # is neither time spent learning nor time learnt; what came before it still counts (a source that
            # delivers bursts between outages, its light never staying, is still a room it cannot learn)
            self.learning_since = None if self.learning_since is None else self.learning_since + gap
            self._learnt_at = None if self._learnt_at is None else self._learnt_at + gap
        self._learning_t = t
        if motion.settling or motion.lighting_change:
            self._learnt_at = None
            self.learning_since = t if self.learning_since is None else self.learning_since
        elif self.learning_since is not None:
            self._learnt_at = t if self._learnt_at is None else self._learnt_at
            if t - self._learnt_at >= self.params.learn_steady_s:
                self.learning_since = self._learnt_at = None

    def process(self, frame_bgr: np.ndarray, t: float, seq: int, models: list[ColourModel] | None = None,
                steady: float | None = None) -> MaskFrame:
        """One frame at ``t`` (the masks' time stamp); the background model runs on ``steady`` (a clock no one sets:
        a wall clock stepped back would stall its learning and its ghost healing for as long), by default ``t``."""
        bgr, grey = self._prepare(frame_bgr)
        greyscale = bgr is None or not self.colour or self._is_grey(bgr)
        steady = t if steady is None else steady
        motion = self.motion.apply(grey if bgr is None else bgr, steady, self._protect if self.params.protect_tracked else None,
                                   self._tracked if self.params.protect_tracked else None, self._settled,
                                   None if greyscale else self._went, None if greyscale else self._walkers)
        self._learning(motion, steady)
        went, self._went_ids = self._went_ids, []
        walkers, self._walker_ids = self._walker_ids, []
        if bgr is not None and motion.image is not None and motion.image.ndim == 3:
            bgr = motion.image  # its colours under the background's light (follow_light)
        cols, rows = self.params.hist_grid
        out = MaskFrame(self.camera, t, seq, motion.mask, np.zeros((rows, cols, HIST_LEN), np.uint16),
                        greyscale=greyscale, lighting_change=motion.lighting_change, settling=motion.settling,
                        ghosts=list(motion.ghosts or []),
                        room_colours=sorted({went[k] for k in motion.room_colours or [] if 0 <= k < len(went)}
                                            | {walkers[k] for k in motion.walkers_named or [] if 0 <= k < len(walkers)}))
        self._protect = self._tracked = self._settled = self._went = self._walkers = None
        self._asked |= set(out.room_colours)
        if greyscale:
            self._ghost_guards(models, motion.mask, out, greyscale)
            return out
        idx = np.flatnonzero(motion.mask)
        if idx.size:  # only the motion pixels are converted to HSV for the histograms
            hsv_px = to_hsv(bgr.reshape(-1, 1, 3)[idx]).reshape(-1, 3)
            hist = cell_histograms_of(hsv_px, idx, motion.mask.shape, (cols, rows))
            few = hist[:, :, :16].sum(axis=2) < self.params.hist_min_px  # hue marginal = motion px of the cell
            hist[few] = 0
            out.cell_hist = hist
        if models:
            self._apply_models(bgr, models, out)
        self._ghost_guards(models, motion.mask, out, greyscale)
        return out

    def _ghost_guards(self, models: list[ColourModel] | None, mask: np.ndarray, out: MaskFrame, greyscale: bool) -> None:
        """Where the tracked people are, for the next frame's background: the races' boxes (kept out of
        start-up ghost healing), those of the races that walked (``settled``: no outline ghost there) and the
        colours of those that went somewhere (colour ghosts), each with where it is.

        A race that walked keeps outline ghosts (and ghost rests) out of its box while nothing says it is on
        a ghost (``_seen``), and out of the blobs in its box that show its colours when something does
        (``_showing``): the race of someone standing still shows their colours there; one left on the ghost
        of someone who went shows the room, and the background holds more of its colours than the frame
        (a race born beside a person walking off that slid back onto their ghost, and counted the slide
        as a walk).  One whose colours cannot say keeps no outline ghost out where a race that has not walked
        and has no colours either is too (``_settled_by``).  Colour ghosts keep their own rule (a blob at least
        half inside the box of a race that went somewhere is not judged): a still part of someone before something of their colours (legs
        before a sofa of their shirt's) shows little of them there too.  The races the detector names (their
        colours the room's on what would otherwise be someone's colour ghost in their box) go out with the
        masks (``MaskFrame.room_colours``), for the tracker to judge."""
        if self._asked:  # the tracker answers a naming by dropping the race's colours and walk (or the race): ghosts are
            # looked for again on the next frame, not up to 0.5 s later
            keeps = {m.race for m in models or [] if not m.still and m.boxes}
            if self._asked - keeps:
                self.motion.look_again()
                self._asked &= keeps
        if models and self.params.colour_ghost_ratio > 0 and not greyscale:  # colour ghosts: the colours of the people who went somewhere
            self._went, self._went_ids = self._coloured([m for m in models if m.travelled], mask.shape)
        if not models or not self.params.protect_tracked:
            return
        self._tracked = self._tracked_area(models, mask.shape)
        if self.params.ghost_edge_ratio > 0:  # only outline ghosts ask where the races that walked are
            walked = [m for m in models if not m.still]
            unseen = [m for m in walked if not greyscale and not self._seen(m, mask, out)]
            ids = {m.race for m in unseen}
            seen = [m for m in walked if m.race not in ids]
            self._settled = self._settled_by(seen, models, mask.shape, out, greyscale)
            if not greyscale and self.params.colour_ghost_ratio > 0:  # to name those that keep an outline ghost with the room's colours
                self._walkers, self._walker_ids = self._coloured(seen, mask.shape)
            if unseen:  # what in their boxes shows their colours may be them still (a fallen person beside a ghost)
                kept = self._showing(unseen, mask, out)
                if kept is not None:
                    self._settled = kept if self._settled is None else self._settled | kept

    def _settled_by(self, walkers: list[ColourModel], models: list[ColourModel], shape: tuple[int, int],
                    out: MaskFrame, greyscale: bool) -> np.ndarray | None:
        """Where outline ghosts do not heal: the boxes of ``walkers`` (races that walked and that nothing says are
        on a ghost), less, for those whose colours cannot say whether they are on a person here (none learnt yet,
        or none applied in this view: ``_seen``'s benefit of the doubt), where a race that has not walked and has
        no colours of its own either is (``still``, no boxes: confirmed, perhaps born on a ghost, its colours
        rejected as the room's).  Two races claim those pixels, and the walker's box is no sign that they are a
        person's: the outline decides.  A race that walked off tom as he set off and stopped on the line of sight
        through the ghost of where he stood, its colours not learnt, held that ghost (and the race born on it) in
        its box for 8 s (stand-restart-go@5 seed 5).  Not on a greyscale frame (no race is judged by colours
        there, and every race on it would be claimed), nor for a walker that is lying (a fallen person whose
        clothes match the floor: their blob may pass for a ghost's, and they must stay seen)."""
        claimers = [] if greyscale else [m for m in models if m.still and not m.boxes]
        claimed = self._tracked_area(claimers, shape) if claimers else None  # (most frames: no mask to build)
        if claimed is None:
            return self._tracked_area(walkers, shape)
        doubted = {m.race for m in walkers if not m.lying and (not m.boxes or m.race not in out.colour)}
        settled = self._tracked_area([m for m in walkers if m.race not in doubted], shape)
        theirs = self._tracked_area([m for m in walkers if m.race in doubted], shape)
        if theirs is not None:
            theirs &= ~claimed
            settled = theirs if settled is None else settled | theirs
        return settled if settled is not None and settled.any() else None

    def _coloured(self, models: list[ColourModel], shape: tuple[int, int]) -> tuple[list | None, list[int]]:
        """Of ``models``, those with valid colours (at most ``max_races``): each one's HSV boxes and where it is
        (its person box), None if none, and their races."""
        ok = [m for m in models if m.boxes and check_boxes(m.boxes) is None][: self.params.max_races]
        return [(m.boxes, self._tracked_area([m], shape)) for m in ok] or None, [m.race for m in ok]

    def _showing(self, models: list[ColourModel], mask: np.ndarray, out: MaskFrame) -> np.ndarray | None:
        """Inside each race's box, the motion blobs on which its colours show (``GHOST_MIN_OUTLINE_PX`` pixels):
        a race not seen in its box as a whole (``_seen``) still keeps these; None: no such blob."""
        n, labels = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
        if n <= 1:
            return None
        kept = np.zeros(mask.shape, bool)
        for model in models:  # _seen gave no benefit of the doubt: each has a box and a colour mask
            x0, y0, x1, y1 = _clipped(model.person[self.camera], mask.shape)
            inside = labels[y0:y1, x0:x1]
            shows = np.bincount(inside[out.colour[model.race][y0:y1, x0:x1]], minlength=n) >= GHOST_MIN_OUTLINE_PX
            shows[0] = False
            kept[y0:y1, x0:x1] |= shows[inside]
        return kept if kept.any() else None

    def _seen(self, model: ColourModel, mask: np.ndarray, out: MaskFrame) -> bool:
        """Nothing says the race is on a ghost: its colours are on at least ``seen_share`` of the motion in
        its box in this frame, or of the rest of its box (the room's colours: no sign either way), or the
        background holds fewer than twice as many of them on that motion, or fewer than
        ``GHOST_MIN_OUTLINE_PX`` pixels' worth.  False: a race on the ghost of someone of its colours (the
        background holds them, the frame the room).  Counted where the colour mask is made (the widened ROI
        in ``colour_scope`` "roi"); a race with no colour mask here, no box, or no motion in its box is
        given the benefit of the doubt."""
        colour = out.colour.get(model.race)
        box = model.person.get(self.camera)
        room = self.motion.room_image
        if self.params.seen_share <= 0 or colour is None or box is None or room is None or room.ndim != 3:
            return True
        x0, y0, x1, y1 = _clipped(box, mask.shape)
        roi = self.roi(model) if self.params.colour_scope == "roi" else None
        if roi is not None:
            x0, y0, x1, y1 = max(x0, roi[0]), max(y0, roi[1]), min(x1, roi[2]), min(y1, roi[3])
        if x1 <= x0 or y1 <= y0:
            return True
        moving, matches = mask[y0:y1, x0:x1], colour[y0:y1, x0:x1]
        n = int(np.count_nonzero(moving))
        share = self.params.seen_share
        shown = int(np.count_nonzero(moving & matches))
        if n == 0 or shown >= share * n:
            return True
        still = moving.size - n
        if still and np.count_nonzero(matches & ~moving) >= share * still:
            return True
        held = int(np.count_nonzero(moving & apply_boxes(to_hsv(room[y0:y1, x0:x1]), model.boxes)))
        return held < max(GHOST_MIN_OUTLINE_PX, 2 * shown)

    # --------------------------------------------------------- colour models
    def roi(self, model: ColourModel) -> tuple[int, int, int, int] | None:
        """The model's ROI for this camera, widened by ``roi_margin`` and clipped to the frame."""
        r = model.roi.get(self.camera)
        if r is None:
            return None
        x0, y0, x1, y1 = (int(v) for v in r)
        if x1 <= x0 or y1 <= y0:
            return None
        mx, my = int((x1 - x0) * self.params.roi_margin), int((y1 - y0) * self.params.roi_margin)
        w, h = self.resolution
        x0, y0, x1, y1 = max(0, x0 - mx), max(0, y0 - my), min(w, x1 + mx), min(h, y1 + my)
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    def _tracked_area(self, models: list[ColourModel], shape: tuple[int, int]) -> np.ndarray | None:
        """Where tracked people are in this camera: each model's person box (else its widened ROI)."""
        area = np.zeros(shape, bool)
        for model in models:
            r = model.person.get(self.camera)
            box = self.roi(model) if r is None else _clipped(r, shape)
            if box is not None and box[2] > box[0] and box[3] > box[1]:
                area[box[1]:box[3], box[0]:box[2]] = True
        return area if area.any() else None

    def _apply_models(self, bgr: np.ndarray, models: list[ColourModel], out: MaskFrame) -> None:
        self.rejected_models = {}
        protect = np.zeros(bgr.shape[:2], bool) if self.params.protect_tracked else None
        hsv = to_hsv(bgr) if self.params.colour_scope == "frame" else None
        sample = to_hsv(np.ascontiguousarray(bgr[::4, ::4])) if hsv is None else hsv[::4, ::4]  # for race_cover
        applied = 0
        for model in models:
            if not model.boxes:  # where a tracked person is, colour not learned yet: nothing to apply
                continue
            why = check_boxes(model.boxes)
            roi = self.roi(model)
            if why is None and roi is None and self.params.colour_scope == "roi":
                why = f"no ROI for camera {self.camera}"
            if why is None and applied >= self.params.max_races:
                why = f"more than max_races={self.params.max_races} races"
            if why is not None:
                self.rejected_models[model.race] = why
                continue
            applied += 1
            if roi is not None:
                x0, y0, x1, y1 = roi
                hsv_roi = hsv[y0:y1, x0:x1] if hsv is not None else to_hsv(bgr[y0:y1, x0:x1])
            if hsv is None:  # scope "roi": the mask only inside the (widened) ROI
                mask = np.zeros(bgr.shape[:2], bool)
                mask[y0:y1, x0:x1] = apply_boxes(hsv_roi, model.boxes)
            else:
                mask = apply_boxes(hsv, model.boxes)
            out.colour[model.race] = mask
            # how much of the whole view matches the model: a person's clothes are a small part
            # of it, a model that learned the floor or a wall matches much more
            out.race_cover[model.race] = float(apply_boxes(sample, model.boxes).mean())
            if roi is not None:
                # re-learning samples: the ROI's pixels that belong to the person (moving, or
                # still and of the race's colour), not the floor and the walls around them
                person = out.motion[y0:y1, x0:x1] | mask[y0:y1, x0:x1]
                out.race_hist[model.race] = hsv_hist(hsv_roi[person])
                if protect is not None:
                    protect[y0:y1, x0:x1] |= mask[y0:y1, x0:x1]
        if protect is not None and protect.any():
            self._protect = cv2.dilate(protect.view(np.uint8), np.ones((5, 5), np.uint8)).view(bool)

