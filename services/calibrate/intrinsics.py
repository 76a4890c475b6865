"""Intrinsics (K, distortion) from views of a board, with per-view rejection.

1. The board is searched in every view (again, with an adaptive threshold, when it is found in
   fewer than ``min_views``: in all of them, or in 8 spread out when none had it); views without
   it are set aside ("no board").
2. ``cv2.calibrateCamera`` on the rest (distortion k1, k2, p1, p2; k3 only with ``k3=True``).
3. Each view's RMS reprojection error; the worst view is dropped when it is above
   ``max(max_view_px, 3 x the median view error)`` and the calibration is redone, until no view
   is (or only ``min_views`` remain).  A dropped view is usually a blurred frame, a board that was
   not flat, or a wrong detection.
4. The result: the camera (rvec = tvec = 0: not placed yet), the overall RMS, each view's fate.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..common.camera import Camera
from . import CalibrateError
from .boards import Board
from .frames import Frame

MIN_VIEWS = 5
MAX_VIEW_PX = 1.0
THOROUGH_SAMPLE = 8


@dataclass
class ViewResult:
    name: str
    status: str  # "used", "no board", "rejected"
    corners: int = 0
    rms_px: float | None = None
    reason: str = ""


@dataclass
class IntrinsicsResult:
    camera: Camera
    rms_px: float
    board: str
    views: list[ViewResult] = field(default_factory=list)
    image_coverage: float = 0.0  # share of a 4 x 4 grid of the image holding board corners

    @property
    def used(self) -> list[ViewResult]:
        return [v for v in self.views if v.status == "used"]

    def save(self, path: str | Path) -> None:
        """OpenCV FileStorage: the camera (``Camera.save``) plus rms_px, board, views_used, views_total."""
        self.camera.save(path)
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_APPEND)
        try:
            fs.write("rms_px", float(self.rms_px))
            fs.write("board", self.board)
            fs.write("views_used", len(self.used))
            fs.write("views_total", len(self.views))
        finally:
            fs.release()


def read_quality(path: str | Path) -> dict:
    """The extra fields of an intrinsics file (rms_px, board, views_used), those present."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    out: dict = {}
    try:
        for name, kind in (("rms_px", "real"), ("board", "string"), ("views_used", "int"), ("views_total", "int")):
            node = fs.getNode(name)
            if not node.empty() and not node.isNone():
                out[name] = node.string() if kind == "string" else (int(node.real()) if kind == "int" else float(node.real()))
    finally:
        fs.release()
    return out


def _view_errors(obj, img, K, dist, rvecs, tvecs) -> list[float]:
    out = []
    for o, i, r, t in zip(obj, img, rvecs, tvecs):
        proj, _ = cv2.projectPoints(o, r, t, K, dist)
        out.append(float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - i) ** 2, axis=1)))))
    return out


def calibrate_intrinsics(frames: list[Frame], board: Board, k3: bool = False, max_view_px: float = MAX_VIEW_PX,
                         min_views: int = MIN_VIEWS) -> IntrinsicsResult:
    if not frames:
        raise CalibrateError("no views to calibrate from", 2)
    h, w = frames[0].image.shape[:2]
    for f in frames:
        if f.image.shape[:2] != (h, w):
            raise CalibrateError(f"{f.name}: {f.image.shape[1]}x{f.image.shape[0]} pixels, but {frames[0].name} is {w}x{h}; "
                                 "give views of one camera at one resolution", 2)
    views = [ViewResult(f.name, "no board") for f in frames]
    dets = [board.detect(f.image) for f in frames]
    if sum(d is not None for d in dets) < min_views:
        # search the others again, thoroughly (uneven light); when no view had the board (a wrong
        # spec, most likely) only THOROUGH_SAMPLE of them, spread out: that search is slow
        again = [i for i, d in enumerate(dets) if d is None]
        if len(again) == len(dets) and len(again) > THOROUGH_SAMPLE:
            again = [again[int(j)] for j in np.linspace(0, len(again) - 1, THOROUGH_SAMPLE)]
        for i in again:
            dets[i] = board.detect(frames[i].image, thorough=True)
    found = []
    for v, det in zip(views, dets):
        if det is not None:
            v.status, v.corners = "used", len(det.image_points)
            found.append((v, det))
    if not found:
        raise CalibrateError(f"no {board.spec} board found in any of the {len(frames)} view(s); check --board "
                             "(a chessboard counts inner corners, COLSxROWS, not squares; a ChArUco board counts squares "
                             "and needs the dictionary it was printed with) and that the board is sharp and whole in view")
    if len(found) < min_views:
        raise CalibrateError(f"the {board.spec} board was found in only {len(found)} of {len(frames)} view(s); "
                             f"at least {min_views} are needed: record more views, tilted and spread over the image")
    flags = 0 if k3 else cv2.CALIB_FIX_K3
    active = list(found)
    while True:
        obj = [d.object_points for _, d in active]
        img = [d.image_points for _, d in active]
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, (w, h), None, None, flags=flags)
        errs = _view_errors(obj, img, K, dist, rvecs, tvecs)
        for (v, _), e in zip(active, errs):
            v.rms_px = round(e, 4)
        limit = max(max_view_px, 3.0 * float(np.median(errs)))
        worst = int(np.argmax(errs))
        if errs[worst] <= limit or len(active) <= min_views:
            break
        v, _ = active.pop(worst)
        v.status, v.reason = "rejected", f"{errs[worst]:.2f} px reprojection error (limit {limit:.2f} px)"
    pts = np.concatenate([d.image_points for _, d in active])
    cells = np.unique(np.clip((pts[:, 0] * 4 / w).astype(int), 0, 3) * 4 + np.clip((pts[:, 1] * 4 / h).astype(int), 0, 3))
    cam = Camera(K, dist.ravel(), np.zeros(3), np.zeros(3), w, h)
    return IntrinsicsResult(cam, float(rms), board.spec, views, len(cells) / 16.0)
