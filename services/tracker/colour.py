"""Colour learning of tracking races (paper III-D), from what capture publishes.

At birth a race learns its colour from the coarse HSV histograms of the *motion pixels* of the
image cells its individuals project into (capture never sends pixels).  Afterwards it is
re-learned periodically from the histogram of the pixels inside the image rectangle of its
fittest individuals (``race_hist``, computed by capture from the ROI the tracker publishes), to
follow lighting changes.  The HSV bins over 35 % of the samples define the colour
(:func:`services.common.colour.boxes_from_hist`).
"""
from __future__ import annotations

import numpy as np

from ..common import colour as hsv
from ..common.schema import HIST_LEN, MaskFrame


def cell_histogram(frames: list[MaskFrame | None], uv: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Sum of the cell histograms of the cells the individuals project into.

    frames: one per camera (None: offline); uv: (C, N, 2) integer pixels; seen: (C, N).
    """
    total = np.zeros(HIST_LEN)
    for c, frame in enumerate(frames):
        if frame is None or frame.greyscale or not seen[c].any():
            continue
        rows, cols = frame.cell_hist.shape[:2]
        h, w = frame.shape
        p = uv[c][seen[c]]
        cells = np.unique((p[:, 1] * rows // h).clip(0, rows - 1) * cols + (p[:, 0] * cols // w).clip(0, cols - 1))
        total += frame.cell_hist.reshape(rows * cols, HIST_LEN)[cells].sum(axis=0)
    return total


def race_histogram(frames: list[MaskFrame | None], race: int, views: np.ndarray | None = None) -> np.ndarray:
    """Sum over cameras (those of ``views``, (C,) bool, when given) of the ROI histograms capture computed for this race."""
    total = np.zeros(HIST_LEN)
    for c, frame in enumerate(frames):
        if frame is not None and race in frame.race_hist and (views is None or views[c]):
            total += frame.race_hist[race]
    return total


def learn(hist: np.ndarray, bin_fraction: float, min_samples: int = 40) -> list[tuple[int, int, int, int, int, int]] | None:
    """HSV boxes from a histogram, or None when there are too few samples to learn from."""
    if hist[:16].sum() < min_samples:
        return None
    boxes = hsv.boxes_from_hist(hist, bin_fraction=bin_fraction)
    return boxes or None


def overlapping(boxes: list[list[tuple[int, int, int, int] | None]]) -> np.ndarray:
    """(C, R) bool: per camera, the races whose box (``boxes[c][r]``, None: not in view) meets another race's."""
    C, R = len(boxes), len(boxes[0]) if boxes else 0
    if R < 2:
        return np.zeros((C, R), bool)
    b = np.array([[(np.nan,) * 4 if x is None else x for x in row] for row in boxes], float)  # (C, R, 4); nan never meets
    x0, y0, x1, y1 = (b[:, :, k] for k in range(4))
    meets = (x0[:, :, None] < x1[:, None, :]) & (x0[:, None, :] < x1[:, :, None]) & (y0[:, :, None] < y1[:, None, :]) & (y0[:, None, :] < y1[:, :, None])
    meets[:, np.arange(R), np.arange(R)] = False
    return meets.any(axis=2)


def roi(uv: np.ndarray, seen: np.ndarray, fitness: np.ndarray, sizes: np.ndarray, pad: int = 4,
        top_fraction: float = 0.3) -> list[tuple[int, int, int, int] | None]:
    """Per camera, the rectangle around the projections of a race's fittest individuals.

    uv: (C, M, 2); seen: (C, M); fitness: (M,); sizes: (C, 2) image (width, height).
    """
    M = len(fitness)
    best = np.argsort(-fitness)[: max(3, int(M * top_fraction))]
    out: list[tuple[int, int, int, int] | None] = []
    for c in range(uv.shape[0]):
        sel = best[seen[c, best]]
        if len(sel) < 3:
            out.append(None)
            continue
        p = uv[c, sel]
        x0, y0 = p.min(axis=0) - pad
        x1, y1 = p.max(axis=0) + pad + 1
        w, h = sizes[c]
        out.append((int(max(0, x0)), int(max(0, y0)), int(min(w, x1)), int(min(h, y1))))
    return out

