"""One simulated scenario, rendered once, fed frame by frame to capture and to a tracker.

    scene = Scene("walk")                           # capture only: masks for the baselines
    scene = Scene("walk", tracker="ours")           # capture -> services.tracker (-> alarms)
    scene = Scene("walk", tracker="paper_loop")     # capture -> the loop baseline (-> alarms)
    for f in scene.frames(duration_s=10):
        f.t, f.masks, f.truth, f.tracker, f.alarms

With a tracker the frames go through ``services.replay.pipeline.RoomPipeline`` (the cores
``eldercare replay`` runs), so capture applies that tracker's colour models and the alarm
engine, when asked for, reads its tracks; ``f.masks`` are the very masks that tracker got, and
a baseline run on them sees what it saw.  Without one, capture runs alone (no colour models:
no colour masks, and no tracked pixels kept out of its background updates).

``score`` puts (t, tracks, truth) steps through ``services.replay.evaluate.Evaluator``, the
scoring of ``bench/bench_tracker.py accuracy``, and ``fall_alarms`` picks fall alarm changes.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator

from services.common.schema import MaskFrame
from services.replay.evaluate import Evaluator
from services.replay.pipeline import RoomPipeline
from services.replay.simsite import site_for_simulation
from services.sim.world import Simulation
from services.tracker.core import TrackerOutput

TRACKERS = (None, "ours", "paper_loop")


@dataclass
class SceneFrame:
    index: int
    t: float
    masks: dict[str, MaskFrame | None]  # camera -> capture's output (None: no frame from that camera)
    truth: list[dict]  # PersonTruth.to_dict() of every person of the scenario
    tracker: TrackerOutput | None = None  # the scene's tracker's output for these masks
    alarms: list[dict] = field(default_factory=list)  # AlarmChange.to_json() raised at this step


class Scene:
    """A scenario's cameras through capture, optionally into a tracker and the alarm engine."""

    def __init__(self, scenario: str | Path | Simulation, seed: int = 0, tracker: str | None = None, alarms: bool = False,
                 tracker_params: dict[str, Any] | None = None, rules: dict[str, Any] | None = None,
                 capture: dict[str, Any] | None = None):
        if tracker not in TRACKERS:
            raise ValueError(f"tracker must be one of {', '.join(map(str, TRACKERS))}, got {tracker!r}")
        if alarms and tracker is None:
            raise ValueError("alarms need a tracker (tracker='ours' or 'paper_loop')")
        self.sim = scenario if isinstance(scenario, Simulation) else Simulation(scenario, seed=seed)
        self.site = site_for_simulation(self.sim, tracker=tracker_params, rules=rules)
        self.room = self.site.rooms[0]
        if capture:
            for cam in self.room.cameras:
                cam.capture = type(cam.capture).model_validate({**cam.capture.model_dump(), **capture})  # checked, as a site file's
        self.cameras = {c.id: self.site.camera_model(self.room.id, c.id) for c in self.room.cameras}
        self.tracker = tracker
        self.pipeline = RoomPipeline(self.site, self.room.id, seed=seed, alarms=alarms)
        if tracker == "paper_loop":
            from .paper_loop import PaperLoopTracker

            # RoomPipeline only calls tracker.step(t, masks) and reads tracks, lost and models
            self.pipeline.tracker = PaperLoopTracker(self.room, self.cameras, self.room.tracker, seed=seed)
        self._seq = 0

    @property
    def fps(self) -> float:
        return self.sim.fps

    def frames(self, duration_s: float | None = None, start_s: float = 0.0) -> Iterator[SceneFrame]:
        """Frames from ``start_s`` to ``duration_s`` (default: the whole scenario), in order.

        The capture cores (and the tracker) keep their state from one call to the next: call it
        once per scene, or with consecutive windows.
        """
        sim = self.sim
        n = sim.frame_count() if duration_s is None else min(sim.frame_count(), int(round(duration_s * sim.fps)))
        for i in range(int(round(start_s * sim.fps)), n):
            t = sim.time(i)
            images = {c: (None if sim.camera_failed(c, t) else sim.render(c, i).image) for c in sim.camera_ids}
            truth = sim.truth(i).to_dict()["people"]
            if self.tracker is None:
                self._seq += 1
                masks = {c: (None if img is None else self.pipeline.captures[c].process(img, t, self._seq))
                         for c, img in images.items()}
                yield SceneFrame(i, t, masks, truth)
            else:
                res = self.pipeline.step(t, images)
                yield SceneFrame(i, t, res.masks, truth, res.tracker, [a.to_json() for a in res.alarms])


def score(steps: Iterable[tuple[float, list[dict], list[dict]]], warmup_s: float = 2.0, **evaluator: Any) -> dict:
    """Evaluator summary of (t, track dicts, truth dicts) steps (see services/replay/evaluate.py)."""
    ev = Evaluator(warmup_s=warmup_s, **evaluator)
    for t, tracks, truth in steps:
        ev.add(t, tracks, truth)
    return ev.score.summary()


def fall_alarms(changes: Iterable[dict], state: str | None = "confirmed") -> list[dict]:
    """The fall alarm changes (``AlarmChange.to_json()`` dicts) in ``state`` (None: every state)."""
    return [c for c in changes if c.get("kind") == "fall" and (state is None or c.get("state") == state)]
