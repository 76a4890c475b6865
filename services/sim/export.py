"""``eldercare sim render``: a scenario written out as files any tool can use.

OUT/
  <camera>.avi            one video per camera (Motion-JPEG by default; FFV1 for lossless)
  calibration/<camera>.yaml  OpenCV FileStorage calibration (Camera.save) at the video's size
  site.yaml               a site file (services.common.config.load_site) with one room and these cameras
  truth.jsonl             one line per frame: time, people (torso, centroid, head, posture, flags, visibility)
  events.jsonl            one line per event: entered, left, fall_start, reached_floor, got_up
  scenario.yaml           the scenario as it was rendered
Failed cameras write black frames, so frame i of every video is t = i / fps.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import yaml

from .scenario import Scenario, load_scenario
from .world import Simulation

CODECS = {"MJPG": ".avi", "FFV1": ".avi", "mp4v": ".mp4"}


@dataclass(frozen=True)
class RenderSummary:
    out_dir: Path
    videos: dict[str, Path]
    frames: int
    site: Path
    truth: Path
    events: Path


def _room_id(name: str) -> str:
    rid = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-_") or "room"
    return rid if rid[0].isalnum() else f"r{rid}"


def site_document(scenario: Scenario, videos: dict[str, str], calibrations: dict[str, str], site_id: str = "sim") -> dict:
    """A site file's content for the rendered cameras (paths relative to the site file)."""
    cams = []
    for cid in videos:
        spec = scenario.sim_camera(cid)
        cams.append({"id": cid, "source": videos[cid], "resolution": list(spec.resolution), "fps": scenario.fps,
                     "colour": spec.colour, "realtime": False, "calibration": {"file": calibrations[cid]}})
    return {"site": site_id, "rooms": [{"id": _room_id(scenario.name), "name": scenario.description[:80] or scenario.name,
                                        "bounds": {"min": [0.0, 0.0, 0.0], "max": list(scenario.room.size)}, "cameras": cams}]}


def render_scenario(scenario: Scenario | str | Path, out_dir: str | Path, seed: int = 0, codec: str = "MJPG",
                    cameras: list[str] | None = None, duration_s: float | None = None) -> RenderSummary:
    """Render every (or the chosen) camera of a scenario into out_dir; see the module docstring for the files."""
    if codec not in CODECS:
        raise ValueError(f"codec {codec!r}: expected one of {', '.join(CODECS)}")
    scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    sim = Simulation(scenario, seed=seed)
    ids = list(cameras) if cameras else sim.camera_ids
    unknown = [c for c in ids if c not in sim.camera_ids]
    if unknown:
        raise ValueError(f"no camera {', '.join(unknown)} in scenario {scenario.name!r} (cameras: {', '.join(sim.camera_ids)})")
    frames = sim.frame_count()
    if duration_s is not None:
        frames = min(frames, max(1, int(round(duration_s * sim.fps))))
    out = Path(out_dir)
    (out / "calibration").mkdir(parents=True, exist_ok=True)
    videos, calibs, writers = {}, {}, {}
    for cid in ids:
        cam = sim.camera(cid)
        calibs[cid] = f"calibration/{cid}.yaml"
        cam.save(out / calibs[cid])
        videos[cid] = f"{cid}{CODECS[codec]}"
        w = cv2.VideoWriter(str(out / videos[cid]), cv2.VideoWriter_fourcc(*codec), sim.fps, (cam.width, cam.height))
        if not w.isOpened():
            raise OSError(f"OpenCV cannot write {out / videos[cid]} with codec {codec}")
        writers[cid] = w
    try:
        with open(out / "truth.jsonl", "w") as truth_file:
            for i in range(frames):
                for cid in ids:
                    writers[cid].write(sim.render(cid, i).image)
                truth_file.write(json.dumps(sim.truth(i).to_dict()) + "\n")
    finally:
        for w in writers.values():
            w.release()
    end_t = frames / sim.fps
    with open(out / "events.jsonl", "w") as f:
        for e in sim.events():
            if e.t < end_t:
                f.write(json.dumps(e.to_dict()) + "\n")
    (out / "site.yaml").write_text(yaml.safe_dump(site_document(scenario, videos, calibs), sort_keys=False))
    (out / "scenario.yaml").write_text(yaml.safe_dump(scenario.model_dump(mode="json", exclude_none=True), sort_keys=False))
    return RenderSummary(out, {c: out / v for c, v in videos.items()}, frames, out / "site.yaml", out / "truth.jsonl", out / "events.jsonl")
