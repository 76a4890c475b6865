"""Two views whose sight lines run along one line: how far off the tracker places a person there.

The calibration report warns where a room's floor is seen only by cameras whose sight lines cross
at under ``crossing_min_deg`` on the floor plan (services/calibrate/report.py, ``crossing_grid``).
This measures why: a scenario of the library run through capture and the tracker with only two of
its cameras, facing each other across the room (cam1 and cam3, opposite corners) or side by side
on one wall (cam1 and cam2), and with all four; each scored frame's 3D error (the nearest track to
each person's torso, within the accuracy table's 0.75 m: else the person is not tracked then) goes in
the band of the crossing angle at where the person is.

    .venv/bin/python bench/bench_crossing.py                 # walk, 20 s
    .venv/bin/python bench/bench_crossing.py --scenario cross-2 --seconds 22
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from bench import variants  # noqa: E402
from bench.baselines.common import Scene  # noqa: E402
from services.calibrate.report import crossing_grid  # noqa: E402

SETUPS = ("two, facing", "two, one wall", "four corners")  # bench/variants.py: cam1 and cam3; cam1 and cam2; all four
BANDS = ((0.0, 15.0), (15.0, 30.0), (30.0, 45.0), (45.0, 90.01))
CELL_M = 0.1
WARMUP_S = 2.0
MATCH_M = 0.75  # the accuracy table's matching distance (services/replay/evaluate.py)


def measure(name: str = "walk", seconds: float | None = 20.0, setup: str = "four corners", seed: int = 0) -> dict:
    """Per band of crossing angle (degrees): scored frames, median and p95 3D error (m)."""
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        scene = Scene(variants.write(name, Path(tmp), setup), seed=seed, tracker="ours")
    room = scene.room
    models = {c.id: scene.site.camera_model(room.id, c.id) for c in room.cameras}
    lo = np.asarray(room.bounds.min, float)
    angle = crossing_grid(models, room.bounds.min, room.bounds.max, CELL_M)
    ny, nx = angle.shape
    at, err = [], []  # per scored frame and person: the crossing angle where they are, the nearest track's error (inf: none)
    for f in scene.frames(seconds):
        if f.t < WARMUP_S:
            continue
        tracks = np.array([[t.x, t.y, t.z] for t in f.tracker.tracks]).reshape(-1, 3)
        for person in f.truth:
            if not person.get("in_room", True):
                continue
            torso = np.asarray(person["torso"], float)
            j, i = np.clip(((torso[:2] - lo[:2]) / CELL_M).astype(int), 0, [nx - 1, ny - 1])
            at.append(angle[i, j])
            err.append(float(np.linalg.norm(tracks - torso, axis=1).min()) if len(tracks) else np.inf)
    at_a, err_a = np.array(at), np.array(err)
    found = err_a <= MATCH_M  # as the accuracy table matches: a track further off is not this person's
    bands = []
    for a0, a1 in BANDS:
        m = (at_a >= a0) & (at_a < a1)
        k = m & found
        bands.append({"from_deg": a0, "to_deg": min(a1, 90.0), "frames": int(m.sum()),
                      "tracked_fraction": round(float(k.sum() / m.sum()), 4) if m.any() else None,
                      "median_error_m": round(float(np.median(err_a[k])), 4) if k.any() else None,
                      "p95_error_m": round(float(np.percentile(err_a[k], 95)), 4) if k.any() else None})
    one = np.isnan(at_a)
    return {"scenario": name, "seconds": seconds if seconds is not None else scene.sim.scenario.duration_s, "seed": seed, "cameras": list(models), "bands": bands, "frames_one_view": int(one.sum()),
            "tracked_fraction": round(float(found.mean()), 4) if len(found) else None,
            "median_error_m": round(float(np.median(err_a[found])), 4) if found.any() else None}


def sweep(name: str = "walk", seconds: float | None = 20.0) -> dict:
    """Every setup of SETUPS on one scenario (``seconds``: from its start; None: all of it)."""
    return {"rows": [{"setup": setup, **measure(name, seconds, setup)} for setup in SETUPS]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="walk")
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args(argv)
    print(json.dumps(sweep(args.scenario, args.seconds), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
