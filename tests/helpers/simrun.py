"""Run a simulated scenario through the real capture -> tracker (-> alarm) cores, in process."""
from __future__ import annotations

from dataclasses import dataclass, field

from services.replay.evaluate import Evaluator
from services.replay.pipeline import RoomPipeline
from services.replay.simsite import site_for_simulation
from services.sim.world import Simulation


@dataclass
class SimRun:
    sim: Simulation
    steps: list = field(default_factory=list)  # (t, [track dicts], [truth dicts])
    alarms: list = field(default_factory=list)  # AlarmChange.to_json()
    evaluator: Evaluator | None = None
    pipeline: RoomPipeline | None = None  # the capture -> tracker (-> alarm) cores, as they ended

    @property
    def summary(self) -> dict:
        return self.evaluator.score.summary()

    def tracks_at(self, t: float) -> list[dict]:
        return min(self.steps, key=lambda s: abs(s[0] - t))[1]


def run_scenario(name: str, duration_s: float | None = None, seed: int = 0, alarms: bool = False, tracker: dict | None = None,
                 rules: dict | None = None, room: dict | None = None, capture: dict | None = None, start_s: float = 0.0,
                 warmup_s: float = 2.0, cameras_override: dict | None = None) -> SimRun:
    """cameras_override: camera id -> Camera, calibrations the tracker uses instead of the true ones."""
    sim = Simulation(name, seed=seed)
    site = site_for_simulation(sim, tracker=tracker, rules=rules, room=room, cameras_override=cameras_override)
    if capture:
        for cam in site.rooms[0].cameras:
            cam.capture = type(cam.capture).model_validate({**cam.capture.model_dump(), **capture})  # checked, as a site file's
    pipe = RoomPipeline(site, site.rooms[0].id, seed=seed, alarms=alarms)
    run = SimRun(sim, evaluator=Evaluator(warmup_s=warmup_s), pipeline=pipe)
    n = sim.frame_count() if duration_s is None else min(sim.frame_count(), int(round(duration_s * sim.fps)))
    for i in range(int(start_s * sim.fps), n):
        t = sim.time(i)
        frames = {c: (None if sim.camera_failed(c, t) else sim.render(c, i).image) for c in sim.camera_ids}
        res = pipe.step(t, frames)
        tracks = [tr.to_dict() for tr in res.tracker.tracks]
        truth = sim.truth(i).to_dict()["people"]
        run.steps.append((t, tracks, truth))
        run.alarms += [a.to_json() for a in res.alarms]
        run.evaluator.add(t, tracks, truth)
    return run
