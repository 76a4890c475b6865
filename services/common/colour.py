"""HSV colour helpers shared by capture (applies colour models) and the tracker (learns them).

Layout of a histogram (``HIST_BINS`` in :mod:`services.common.schema`): the *marginals* of the
three HSV channels, concatenated -- 16 hue bins over OpenCV hue 0..179, then 8 saturation and
8 value bins over 0..255, 32 counts in all.  Marginals, not a joint 3-D histogram: they are what
the paper's colour learning reads (section III-D: the bins with more than 35 % of the samples
define the race's colour) and they say nothing about where in the image a pixel was.

A colour model is a list of HSV *boxes* ``(h_lo, h_hi, s_lo, s_hi, v_lo, v_hi)`` in OpenCV
ranges, bounds inclusive.  A box whose ``h_lo > h_hi`` wraps around red (e.g. 170..5).

Tolerances chosen here (the paper keeps "one tolerance on each colour channel" without values):
hue +-2 (of 180, about 4 degrees: brown floors and wood sit just next to reds), saturation +-24, value +-40 (of 256).  Value gets the widest
tolerance because shading and lighting move it most; hue is the most stable channel for
saturated clothes.  Clothes with little saturation (white, grey, black) have a meaningless hue,
so a model whose saturation stays below ``ACHROMATIC_S`` takes the whole hue circle, and a dark
one (value below ``DARK_V``: black clothes, where hue and saturation are sensor noise) any hue
and saturation.
"""
from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from .schema import HIST_BINS, HIST_LEN

Box = tuple[int, int, int, int, int, int]

H_BINS, S_BINS, V_BINS = HIST_BINS
HUE_MAX = 180  # OpenCV 8-bit hue is 0..179
TOLERANCE = (2, 24, 40)  # (hue, saturation, value)
ACHROMATIC_S = 48  # saturation below this: hue is noise, the colour is grey or white
DARK_V = 64  # value below this: hue and saturation are noise, the colour is black
MIN_BOX_SPAN = (8, 24, 24)  # smallest (hue, sat, value) extent capture accepts in a box
MAX_BOXES = 4  # boxes per model capture accepts

# bin of every 8-bit value, per channel (hue values 180..255 never occur; clipped anyway)
_H_LUT = np.minimum(np.arange(256) * H_BINS // HUE_MAX, H_BINS - 1).astype(np.intp)
_S_LUT = (np.arange(256) * S_BINS // 256).astype(np.intp)
_V_LUT = (np.arange(256) * V_BINS // 256).astype(np.intp)
_H_EDGES = [(b * HUE_MAX + H_BINS - 1) // H_BINS for b in range(H_BINS + 1)]  # first hue of each bin


def to_hsv(bgr: np.ndarray) -> np.ndarray:
    """(H, W, 3) BGR uint8 -> (H, W, 3) HSV uint8 (OpenCV ranges: H 0..179, S and V 0..255)."""
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)


def _bins(hsv_pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return _H_LUT[hsv_pixels[:, 0]], _S_LUT[hsv_pixels[:, 1]], _V_LUT[hsv_pixels[:, 2]]


def hsv_hist(hsv_pixels: np.ndarray) -> np.ndarray:
    """(N, 3) HSV uint8 pixels -> (HIST_LEN,) float64 counts: hue, saturation, value marginals."""
    px = np.asarray(hsv_pixels, dtype=np.uint8).reshape(-1, 3)
    h, s, v = _bins(px)
    return np.concatenate([np.bincount(h, minlength=H_BINS), np.bincount(s, minlength=S_BINS),
                           np.bincount(v, minlength=V_BINS)]).astype(np.float64)


@lru_cache(maxsize=16)
def _cell_map(height: int, width: int, cols: int, rows: int) -> np.ndarray:
    """(H*W,) row-major cell index of every pixel for a (cols x rows) grid."""
    r = np.arange(height) * rows // height
    c = np.arange(width) * cols // width
    out = (r[:, None] * cols + c[None, :]).ravel().astype(np.intp)
    out.setflags(write=False)
    return out


def cell_histograms(hsv: np.ndarray, motion: np.ndarray, grid: tuple[int, int] = (8, 6)) -> np.ndarray:
    """HSV marginal histograms of the motion pixels of each cell of a (cols, rows) grid.

    hsv: (H, W, 3) uint8; motion: (H, W) bool.  Returns (rows, cols, HIST_LEN) uint16 (saturating).
    """
    idx = np.flatnonzero(motion)
    return cell_histograms_of(hsv.reshape(-1, 3)[idx], idx, motion.shape, grid)


def cell_histograms_of(hsv_pixels: np.ndarray, idx: np.ndarray, shape: tuple[int, int], grid: tuple[int, int] = (8, 6)) -> np.ndarray:
    """:func:`cell_histograms` from the HSV values ``(N, 3)`` of the pixels at flat indices ``idx``
    of an image of ``shape`` (H, W): lets a caller convert only the motion pixels to HSV."""
    cols, rows = int(grid[0]), int(grid[1])
    height, width = shape
    if idx.size == 0:
        return np.zeros((rows, cols, HIST_LEN), np.uint16)
    cell = _cell_map(height, width, cols, rows)[idx] * HIST_LEN
    h, s, v = _bins(hsv_pixels)
    flat = np.concatenate([cell + h, cell + (H_BINS + s), cell + (H_BINS + S_BINS + v)])
    counts = np.bincount(flat, minlength=rows * cols * HIST_LEN)
    return np.minimum(counts, np.iinfo(np.uint16).max).astype(np.uint16).reshape(rows, cols, HIST_LEN)


# ------------------------------------------------------------ colour learning
def _runs(bins: list[int], n: int, circular: bool) -> list[list[int]]:
    """Sorted bin indices grouped into runs of adjacent bins (joined across the wrap if circular)."""
    runs: list[list[int]] = []
    for b in sorted(bins):
        if runs and b == runs[-1][-1] + 1:
            runs[-1].append(b)
        else:
            runs.append([b])
    if circular and len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == n - 1:
        runs[0] = runs.pop() + runs[0]  # a run across the wrap (reds)
    return runs


def _select(counts: np.ndarray, fraction: float, circular: bool) -> list[list[int]]:
    """Runs of adjacent bins (lists of bin indices) that define the colour on one channel.

    The paper's rule: the bins holding more than ``fraction`` of the samples.  A colour whose
    samples straddle a bin edge (or the hue wrap, for reds) splits over two neighbouring bins,
    so the rule is applied to *runs* of adjacent well-filled bins (each at least a third of
    ``fraction``): a run holding more than ``fraction`` is selected whole.  If no run does (a
    spread-out channel), the window grown from the peak towards its larger neighbour until it
    holds more than ``fraction`` stands in for it.
    """
    n = len(counts)
    total = counts.sum()
    filled = np.flatnonzero(counts >= fraction * total / 3).tolist()
    chosen = [r for r in _runs(filled, n, circular) if counts[[b % n for b in r]].sum() > fraction * total]
    chosen = [r for r in chosen if len(r) <= max(2, n // 4)] or chosen  # a run over a quarter of the channel is no colour
    if not chosen:
        lo = hi = int(np.argmax(counts))
        held = counts[lo]
        while held <= fraction * total and hi - lo + 1 < n:
            left, right = lo - 1, hi + 1
            lv = counts[left % n] if (circular or left >= 0) else -1
            rv = counts[right % n] if (circular or right < n) else -1
            if rv >= lv:
                hi, held = right, held + rv
            else:
                lo, held = left, held + lv
        chosen = _runs([b % n for b in range(lo, hi + 1)], n, circular)
    return chosen


def _linear_span(run: list[int], bins: int, tol: int) -> tuple[int, int]:
    width = 256 // bins
    return max(0, min(run) * width - tol), min(255, (max(run) + 1) * width - 1 + tol)


def boxes_from_hist(hist: np.ndarray, bin_fraction: float = 0.35, tolerance: tuple[int, int, int] = TOLERANCE) -> list[Box]:
    """A race's colour model from the marginal HSV histogram of its samples (paper III-D).

    hist: (HIST_LEN,) counts.  Returns HSV boxes (one per run of selected hue bins, each with the
    span of the selected saturation and value bins), widened by ``tolerance``; ``[]`` when the
    histogram is empty.  Low-saturation colours get the whole hue circle (hue is noise there).
    """
    hist = np.asarray(hist, dtype=np.float64).ravel()
    if hist.shape != (HIST_LEN,):
        raise ValueError(f"expected a histogram of {HIST_LEN} counts, got shape {hist.shape}")
    h, s, v = hist[:H_BINS], hist[H_BINS:H_BINS + S_BINS], hist[H_BINS + S_BINS:]
    if h.sum() <= 0 or s.sum() <= 0 or v.sum() <= 0:
        return []
    th, ts, tv = tolerance
    s_runs = _select(s, bin_fraction, circular=False)
    v_runs = _select(v, bin_fraction, circular=False)
    s_lo, s_hi = _linear_span([b for r in s_runs for b in r], S_BINS, ts)
    v_lo, v_hi = _linear_span([b for r in v_runs for b in r], V_BINS, tv)
    if v_hi - tv < DARK_V:  # black and near black: hue and saturation are noise
        return [(0, HUE_MAX - 1, 0, 255, v_lo, v_hi)]
    if s_hi - ts < ACHROMATIC_S:  # grey or white: any hue
        return [(0, HUE_MAX - 1, s_lo, s_hi, v_lo, v_hi)]
    boxes = []
    for run in _select(h, bin_fraction, circular=True)[:MAX_BOXES]:
        lo = (_H_EDGES[run[0]] - th) % HUE_MAX
        hi = (_H_EDGES[run[-1] + 1] - 1 + th) % HUE_MAX
        if len(run) * (HUE_MAX / H_BINS) + 2 * th >= HUE_MAX:
            lo, hi = 0, HUE_MAX - 1
        boxes.append((int(lo), int(hi), s_lo, s_hi, v_lo, v_hi))
    return boxes


# ------------------------------------------------------------ applying models
def box_span(box: Box) -> tuple[int, int, int]:
    """(hue, saturation, value) extent of a box, in values covered (hue counts across the wrap)."""
    h_lo, h_hi, s_lo, s_hi, v_lo, v_hi = box
    hue = (h_hi - h_lo) % HUE_MAX + 1 if h_lo != h_hi else 1
    return hue, s_hi - s_lo + 1, v_hi - v_lo + 1


def check_boxes(boxes: list[Box]) -> str | None:
    """None when capture may apply these boxes, else why not.

    Limits keep a colour model from being a probe of the image: at most ``MAX_BOXES`` boxes,
    each at least ``MIN_BOX_SPAN`` wide on every channel, values within the OpenCV ranges.
    """
    if not boxes:
        return "no boxes"
    if len(boxes) > MAX_BOXES:
        return f"{len(boxes)} boxes (at most {MAX_BOXES})"
    for box in boxes:
        h_lo, h_hi, s_lo, s_hi, v_lo, v_hi = box
        if not (0 <= h_lo < HUE_MAX and 0 <= h_hi < HUE_MAX and 0 <= s_lo <= s_hi <= 255 and 0 <= v_lo <= v_hi <= 255):
            return f"box {list(box)} is outside the HSV ranges (H 0..179, S and V 0..255, lo <= hi)"
        span = box_span(box)
        if any(a < b for a, b in zip(span, MIN_BOX_SPAN)):
            return f"box {list(box)} is narrower than {MIN_BOX_SPAN} (hue, sat, value)"
    return None


def apply_boxes(hsv: np.ndarray, boxes: list[Box]) -> np.ndarray:
    """(H, W) bool: pixels of ``hsv`` inside any of the boxes (cv2.inRange; wrapped hue split in two)."""
    out = np.zeros(hsv.shape[:2], np.uint8)
    for h_lo, h_hi, s_lo, s_hi, v_lo, v_hi in boxes:
        ranges = [(h_lo, h_hi)] if h_lo <= h_hi else [(h_lo, HUE_MAX - 1), (0, h_hi)]
        for lo, hi in ranges:
            cv2.bitwise_or(out, cv2.inRange(hsv, (lo, s_lo, v_lo), (hi, s_hi, v_hi)), dst=out)
    return out != 0


def display_colour(boxes: list[Box]) -> str:
    """"#rrggbb" of the centre of the first box (for dashboards); grey when there is none."""
    if not boxes:
        return "#808080"
    h_lo, h_hi, s_lo, s_hi, v_lo, v_hi = boxes[0]
    hue = (h_lo + box_span(boxes[0])[0] // 2) % HUE_MAX
    px = np.array([[[hue, (s_lo + s_hi) // 2, (v_lo + v_hi) // 2]]], np.uint8)
    b, g, r = cv2.cvtColor(px, cv2.COLOR_HSV2BGR)[0, 0]
    return f"#{int(r):02x}{int(g):02x}{int(b):02x}"
