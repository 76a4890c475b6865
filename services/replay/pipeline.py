"""capture -> tracker -> alarm for one room, run in lockstep with no bus.

The same cores the services run: each camera's frame i goes through its ``CaptureCore`` (with
the colour models the tracker published after the previous iteration), the room's
``TrackerCore`` fuses the masks, and the site's ``AlarmEngine`` evaluates the tracks.  Used by
``eldercare replay``, the tests and the benchmarks.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..capture.core import CaptureCore
from ..common.config import Site
from ..common.schema import ColourModel, MaskFrame
from ..tracker.core import TrackerCore, TrackerOutput


@dataclass
class StepResult:
    t: float
    tracker: TrackerOutput
    alarms: list = field(default_factory=list)  # AlarmChange
    masks: dict[str, MaskFrame | None] = field(default_factory=dict)


class RoomPipeline:
    def __init__(self, site: Site, room_id: str, seed: int | None = 0, alarms: bool = True):
        self.site = site
        self.room = site.room(room_id)
        self.captures = {
            c.id: CaptureCore(c.capture, c.id, tuple(c.resolution), c.fps, c.colour) for c in self.room.cameras
        }
        cameras = {c.id: site.camera_model(room_id, c.id) for c in self.room.cameras}
        self.tracker = TrackerCore(self.room, cameras, self.room.tracker, seed=seed)
        self.models: list[ColourModel] = []
        self.engine = None
        if alarms:
            from ..alarm.engine import AlarmEngine

            self.engine = AlarmEngine(site)
        self.seq = 0

    def step(self, t: float, frames: dict[str, np.ndarray | None]) -> StepResult:
        """frames: camera id -> BGR frame at time t (None: no frame from that camera)."""
        self.seq += 1
        masks = {
            cid: (self.captures[cid].process(frame, t, self.seq, self.models) if frame is not None else None)
            for cid, frame in frames.items()
        }
        out = self.tracker.step(t, masks)
        self.models = out.models
        changes = []
        if self.engine is not None:
            changes = list(self.engine.observe(self.room.id, t, out.tracks, out.lost)) + list(self.engine.tick(t))
        return StepResult(t, out, changes, masks)
