"""Baseline: the single-camera fall detector of the classic literature (bounding-box aspect ratio).

One camera's motion mask; its largest connected component (``cv2.connectedComponentsWithStats``)
of at least ``min_area_px`` pixels is the person.  When that blob's box is wider than tall by
more than ``ratio`` (w / h > ratio) the person is taken to be lying: a fall alarm is suspected
at once and confirmed when the blob stays lying for ``dwell_s``; the blob upright again for
``getup_s`` cancels a suspected alarm and resolves a confirmed one.  No 3D, no notion of
furniture: lying on the bed looks like lying on the floor, and a person lying along the
camera's line of sight looks upright.

A frame that tells nothing (no frame, capture learning its background or re-learning it after
a lighting change, no blob big enough) changes nothing: the timers run on and are read at
the next frame that shows a blob.

Output: alarm changes as ``AlarmChange.to_json()`` dicts (``kind`` "fall", ``state``
suspected / confirmed / cancelled / resolved, ``started``, ``t``, ``camera``), the records our
alarm engine writes, so the same code counts alarms for both.
"""
from __future__ import annotations

from typing import Iterable

import cv2
import numpy as np

from services.alarm.lifecycle import AlarmChange, new_alarm_id
from services.common.schema import MaskFrame


def largest_blob(mask: np.ndarray, min_area_px: int = 100) -> tuple[int, int, int, int, int] | None:
    """(x, y, w, h, area) of the largest 8-connected component of at least ``min_area_px`` pixels."""
    n, _, stats, _ = cv2.connectedComponentsWithStats(np.ascontiguousarray(mask, dtype=np.uint8), connectivity=8)
    if n < 2:
        return None
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    x, y, w, h, area = (int(v) for v in stats[k])
    return (x, y, w, h, area) if area >= min_area_px else None


class AspectRatioFallDetector:
    def __init__(self, camera: str, room: str = "room", ratio: float = 1.0, dwell_s: float = 60.0, getup_s: float = 2.0,
                 min_area_px: int = 100):
        if ratio <= 0:
            raise ValueError(f"ratio must be positive, got {ratio}")
        if dwell_s < 0 or getup_s < 0:
            raise ValueError(f"dwell_s and getup_s must not be negative, got {dwell_s} and {getup_s}")
        self.camera = camera
        self.room = room
        self.ratio = ratio
        self.dwell = dwell_s
        self.getup = getup_s
        self.min_area = min_area_px
        self.state: str | None = None  # None, "suspected" or "confirmed"
        self.alarm_id: str | None = None
        self.started = 0.0
        self.last_ratio: float | None = None  # w / h of the last blob seen
        self._up_since: float | None = None
        self._n = 0

    def observe(self, frame: MaskFrame | None) -> float | None:
        """w / h of the frame's largest blob, or None when the frame tells nothing."""
        if frame is None or frame.settling or frame.lighting_change:
            return None
        if frame.camera != self.camera:
            raise ValueError(f"aspect-ratio detector of camera {self.camera} was given a frame of camera {frame.camera}")
        blob = largest_blob(frame.motion, self.min_area)
        if blob is None:
            return None
        x, y, w, h, _ = blob
        return w / h

    def step(self, t: float, frame: MaskFrame | None) -> list[dict]:
        """One frame of the camera at time t; the alarm changes it causes (``AlarmChange.to_json()``)."""
        r = self.observe(frame)
        if r is None:
            return []
        self.last_ratio = r
        out: list[AlarmChange] = []
        if r > self.ratio:
            self._up_since = None
            if self.state is None:
                self._n += 1
                self.state, self.started = "suspected", t
                self.alarm_id = new_alarm_id("fall", self.room, t, self._n)
                out.append(self._change(t, "suspected", f"camera {self.camera}: largest blob {r:.2f} times wider than tall"))
            elif self.state == "suspected" and t - self.started >= self.dwell:
                self.state = "confirmed"
                out.append(self._change(t, "confirmed", f"lying (w/h > {self.ratio:g}) for {t - self.started:.0f} s"))
        elif self.state is not None:
            self._up_since = t if self._up_since is None else self._up_since
            if t - self._up_since >= self.getup:
                end = "cancelled" if self.state == "suspected" else "resolved"
                out.append(self._change(t, end, f"upright again (w/h {r:.2f})"))
                self.state, self.alarm_id, self._up_since = None, None, None
        return [c.to_json() for c in out]

    def _change(self, t: float, state: str, reason: str) -> AlarmChange:
        return AlarmChange(t=t, alarm_id=self.alarm_id, kind="fall", state=state, room=self.room, started=self.started,
                           reason=reason, camera=self.camera)


def detect(frames: Iterable[tuple[float, dict[str, MaskFrame | None]]], cameras: list[str], **kw) -> dict[str, list[dict]]:
    """One detector per camera over (t, masks) steps: camera -> its alarm changes."""
    dets = {c: AspectRatioFallDetector(c, **kw) for c in cameras}
    out: dict[str, list[dict]] = {c: [] for c in cameras}
    for t, masks in frames:
        for c, d in dets.items():
            out[c] += d.step(t, masks.get(c))
    return out
