"""Capture parameters: background model, motion threshold, colour statistics, watchdog."""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from .base import Model


BOOTSTRAP_SAMPLES = 9  # a background is learnt as the median of this many frames over bootstrap_s


class CaptureParams(Model):
    alpha: float = Field(0.2, ge=0.0, le=1.0, description="Background blend weight of the old background (paper eq. 3).")
    beta_s: float = Field(240.0, gt=0.0, description="Background update interval in seconds (paper: 4 min).")
    diff_threshold: int = Field(25, ge=1, le=255, description="Grey-level difference for a pixel to count as motion.")
    dark_level: float = Field(
        0.0, ge=0.0, le=255.0, description="Dark threshold (opt-in; 60 when on): in a room darker than this mean grey level (measured when the background is learnt), the motion threshold is diff_threshold scaled down with the light (a person is dimmer too), but never under noise_sigmas times the sensor noise. 0 (default): always diff_threshold, as its benchmark (docs/TRACKER.md) tracked more of the night but with a larger error."
    )
    noise_sigmas: float = Field(4.0, gt=0.0, description="In the dark, the motion threshold stays at least this many times the sensor noise (measured from two bootstrap samples).")
    min_blob_px: int = Field(4, ge=0, description="Connected motion blobs smaller than this are noise.")
    lighting_change_fraction: float = Field(
        0.5, gt=0.0, le=1.0, description="If more than this fraction of the frame changes at once, treat it as a lighting change and re-learn the background."
    )
    hist_grid: tuple[int, int] = Field((8, 6), description="Cells (columns, rows) of the coarse HSV histograms for colour learning.")
    stall_timeout_s: float = Field(5.0, gt=0.0, description="No frame for this long: the source is stalled and is reopened.")
    reconnect_backoff_s: tuple[float, float] = Field((0.5, 30.0), description="Reconnect backoff: first and largest delay in seconds.")
    frozen_s: float = Field(60.0, gt=0.0, description="Every frame for this long the same image to the last pixel: the camera, its encoder or its driver hung (a live sensor's noise makes frames differ; a compressed stream repeats a still scene for at most a group of pictures, a few seconds); the camera is reported offline until a frame differs.")
    blind_s: float = Field(60.0, gt=0.0, description="Every frame for this long shows no image of a room (the lens covered, the camera turned to a blank surface, a room too dark to see in): the camera is reported offline (and its masks stop) until a frame shows one. A frame shows none where its 1/16-scale grey image varies (standard deviation) by less than blind_contrast of its mean, or than blind_min_grey.")
    learn_max_s: float = Field(30.0, gt=0.0, description="A camera whose background has been being learnt for this long (it is re-learnt after every lighting change, and its masks are empty meanwhile: a light that changes all the time, a flickering tube, a television in a dark room) sees nothing: it is reported offline (and its masks stop) until a background is learnt; its frames go on being learnt from. At least one re-learning: bootstrap_s + learn_steady_s + 9 frames (each of the bootstrap's 9 samples waits for a frame).")
    learn_steady_s: float = Field(10.0, gt=0.0, description="... and a background counts as learnt, for learn_max_s, once it has stayed learnt this long: a light that changes every few seconds lets it be learnt between changes, its masks mostly empty.")
    blind_contrast: float = Field(0.04, ge=0.0, le=1.0, description="See blind_s: a room's image at 1/16 scale varies by 15-25 % of its mean grey, in daylight or dimmed to 8 % alike; a covered lens by 1-3 %.")
    blind_min_grey: float = Field(1.0, ge=0.0, description="See blind_s: a frame whose 1/16-scale grey image varies by less than this many grey levels shows nothing, whatever its mean (a black lens cap).")
    # ---- additions of the capture service (issue 4); defaults keep the paper's behaviour
    follow_light: float = Field(
        0.03, ge=0.0, le=0.3, description="Light that drifts (clouds, a lamp warming up): when the frame's per-channel gain against the background (median ratio over a sparse grid) is off 1 by more than this share, the frame is scaled back to the background's light before anything is compared with it, and its colours are those of the scaled frame. Larger jumps (lighting_gain_change) re-learn the background instead. 0: off."
    )
    lighting_gain_change: float = Field(
        0.3, gt=0.0, le=1.0, description="A jump of the mean brightness by more than this share (lights on/off, auto exposure) is a lighting change too."
    )
    protect_tracked: bool = Field(
        True, description="Keep the pixels of tracked races (their colour masks inside their ROI, and what moves inside their person boxes) out of background updates, so a person who sits still is not absorbed (the paper absorbs them)."
    )
    colour_scope: Literal["roi", "frame"] = Field(
        "roi", description="roi: a race's colour mask only inside its ROI for this camera, widened by roi_margin (no ROI: no mask); frame: over the whole frame."
    )
    roi_margin: float = Field(0.25, ge=0.0, le=2.0, description="Widen each race's ROI by this share of its size on every side.")
    max_races: int = Field(6, ge=0, le=16, description="At most this many colour masks per frame (a privacy bound: bits per pixel).")
    hist_min_px: int = Field(8, ge=1, description="A cell's histogram is sent only when it holds at least this many motion pixels.")
    bootstrap_s: float = Field(
        2.0, ge=0.0, description="At start and after a lighting change, the background is the per-pixel median of frames over this many seconds (0: the first frame, as in the paper)."
    )
    ghost_s: float = Field(
        0.0, ge=0.0, description="A motion blob in which nothing has moved (no frame difference) for this long is absorbed into the background at once instead of at the next beta update: the ghost a person leaves where they stood when the background was learned. Pixels protected by protect_tracked stay. 0 (default): only the paper's updates (a still person who is absorbed early would leave a ghost when they get up)."
    )
    learned_ghost_s: float = Field(
        1.0, ge=0.0, description="Within 10 s of learning the background, what already differed from it then (someone near a camera while it learned) is absorbed after this long without change. 0: off."
    )
    ghost_edge_ratio: float = Field(
        2.0, ge=0.0, description="Outline ghosts: a still motion blob (no frame difference for learned_ghost_s, at least 1 s) whose outline is this many times more an edge of the background than of the frame is a ghost (what the background holds of someone who has gone) and is absorbed at once, even under a race that has not walked (not under one that has: a person, unless capture names it for colours that are the room's there and the tracker drops its walk: see colour_ghost_ratio); and someone who stood still while a background was learnt (start-up, lights back on) is told from a ghost by their outline and shows. 0: off."
    )
    ghost_rest_s: float = Field(
        3.0, ge=0.0, description="The rest of a ghost: a ghost heals in pieces (the pixels its person covered last, as they went, stop changing last), and the piece left has lost the part of its outline along what healed (the room there now, in the background and the frame alike). A still motion blob (as for outline ghosts) within 2 px of what was healed as a ghost in the last this many seconds whose remaining outline is more an edge of the background than of the frame (not the ghost_edge_ratio: the even split that tells someone standing there from a ghost) is the rest of that ghost and is absorbed at once. 0: off."
    )
    colour_ghost_share: float = Field(
        0.2, ge=0.0, le=1.0, description="Colour ghosts: a still motion blob (as for outline ghosts) at least this share of whose background pixels match the colour model of a race that walked somewhere (the tracker's colour models say travelled: a person, tracked elsewhere now) ..."
    )
    colour_ghost_ratio: float = Field(
        3.0, ge=0.0, description="... and this many times more than its pixels in the frame do, and than the room around it in the frame does (both in the colours of any such race), with less than half of it inside the person box of any such race and none of such a race's colours shown on it inside its box (12 pixels), is a ghost of that person (what the background holds of them where they are no longer) and is absorbed at once, under any race. Someone standing there shows their colours in the frame and stays. Where only races whose colours are the room's around the blob (colour_ghost_share of the ring, at least half their share of the blob), and inside whose box it is someone's ghost by that person's colours, keep a blob from being it, they are named to the tracker (room_colours); so are the races that walked whose colours are the room's on an outline ghost (ghost_edge_ratio) that only their box keeps (their colours on colour_ghost_share of it). Nothing heals for a named race; the tracker drops its model and walk where it was named in two views at least (and min_views) and everywhere it has been since its walk began lies inside its person box in each, and it is not on a body lying down; capture then looks again on the next frame. 0: off (and no naming; none either with colour_ghost_share 0)."
    )
    seen_share: float = Field(
        0.1, ge=0.0, le=1.0, description="Outline ghosts and ghost rests are kept out of the person box of a race that walked while nothing says it is on a ghost: its colours are on at least this share of the motion in that box in the frame, or of the rest of the box (the room's colours), or the background holds fewer than twice as many of them on that motion (or under 12 pixels). A race left on the ghost of someone of its colours who went shows the room there while the background holds them; it still keeps the motion blobs in its box that show 12 pixels of its colours (a fallen person lying against such a ghost). Counted where the colour mask is made (the widened ROI with colour_scope 'roi'). Greyscale cameras, races whose colours are not learned yet or not applied, races with no box in the camera, and boxes with no motion always keep their box. 0: every such race does."
    )
    open_timeout_s: float = Field(10.0, gt=0.0, description="Network sources: give up opening after this long.")

    def min_learn_max_s(self, fps: float) -> float:
        """The longest one re-learning of the background lasts at ``fps``: the bootstrap's samples each wait
        for a frame, and a learnt spell of learn_steady_s ends on one."""
        return self.bootstrap_s + self.learn_steady_s + BOOTSTRAP_SAMPLES / fps
