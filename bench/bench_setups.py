"""The guarantee where the library does not go: falls and lying down under camera setups and people
the scenario library does not have (bench/variants.py).

Each run is a library scenario through capture, the tracker and the alarm engine (dwell 10 s, as
in quick mode), scored by the one thing the product promises: a fall scenario gets a confirmed
fall alarm at or after the faller reached the floor, any other scenario none. Also the median 3D
error and the share of frames each person is tracked, scored as the accuracy table is (one-to-one
matching within 0.75 m; the first 2 s not scored).

    .venv/bin/python bench/bench_setups.py                       # every setup and person variant
    .venv/bin/python bench/bench_setups.py --only-setups
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from bench import variants  # noqa: E402
from bench.baselines.common import Scene, fall_alarms, score  # noqa: E402

DWELL_S = 10.0
WARMUP_S = 2.0
AFTER_FLOOR_S = DWELL_S + 4.0  # a fall scenario runs to this long after the floor
NO_FALL_S = 40.0  # the others: this long (lie-bed: lying from 5 s, for 35 s of it)
SCENES = ("fall-forward", "fall-sideways", "fall-backward", "lie-bed", "walk")
PEOPLE = {  # fall-forward's anna (1.68 m, red shirt, navy trousers, falls forward at (2.0, 2.0)) changed
    "1.45 m": {"height": 1.45},
    "1.95 m": {"height": 1.95},
    "slim (build 0.8)": {"build": 0.8},
    "broad (build 1.4)": {"build": 1.4},
    "clothes in the room's colours": {"shirt": [210, 205, 190], "trousers": [150, 110, 75]},
    "a slower fall (1.5 s)": {"fall": {"direction": "forward", "duration": 1.5}},
    "backward, by the east wall": {"walk_to": [5.3, 2.0], "fall": {"direction": "backward", "duration": 0.9}},
    "forward, by the sofa": {"walk_to": [1.4, 2.7], "fall": {"direction": "forward", "duration": 0.9}},
    "forward, beside the table": {"walk_to": [2.4, 1.6], "fall": {"direction": "forward", "duration": 0.9}},
}


def run_one(name: str, setup: str = "four corners", person: dict | None = None, seed: int = 0) -> dict:
    cv2.setNumThreads(1)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        scene = Scene(variants.write(name, Path(tmp), setup, person), seed=seed, tracker="ours", alarms=True,
                      rules={"fall": {"dwell_s": DWELL_S}})
    floor = next((e.t for e in scene.sim.events() if e.kind == "reached_floor"), None)
    expect = bool(scene.sim.scenario.expect.fall_alarm)
    seconds = min(scene.sim.scenario.duration_s, floor + AFTER_FLOOR_S if floor is not None else NO_FALL_S)
    alarms, steps = [], []
    for f in scene.frames(seconds):
        alarms += f.alarms
        steps.append((f.t, [tr.to_dict() for tr in f.tracker.tracks], f.truth))
    scored = score(steps, warmup_s=WARMUP_S)  # the accuracy table's scoring: one-to-one matching within 0.75 m
    confirmed = [float(a["t"]) for a in fall_alarms(alarms)]
    floor = None if floor is None else float(floor)
    detected = bool(confirmed) and floor is not None and confirmed[0] >= floor
    ok = detected if expect else not confirmed
    return {"scenario": name, "setup": setup, "cameras": len(scene.room.cameras), "expect_fall": expect, "floor_t": floor,
            "confirmed_t": [round(t, 2) for t in confirmed], "delay_s": round(confirmed[0] - floor, 2) if detected else None,
            "ok": ok, "median_error_m": None if np.isnan(scored["median_error_m"]) else scored["median_error_m"],
            "tracked_fraction": round(float(np.mean(list(scored["tracked_fraction"].values()))), 4) if scored["tracked_fraction"] else None,
            "seconds": seconds,
            "wall_s": round(time.perf_counter() - t0, 1)}


def sweep(setups: bool = True, people: bool = True) -> dict:
    rows = []
    if setups:
        rows += [{"variant": "cameras", **run_one(name, setup)} for setup in variants.CAMERA_SETUPS for name in SCENES]
    if people:
        rows += [{"variant": "person", "person": label, **run_one("fall-forward", person=change)} for label, change in PEOPLE.items()]
    return {"dwell_s": DWELL_S, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only-setups", action="store_true")
    ap.add_argument("--only-people", action="store_true")
    args = ap.parse_args(argv)
    res = sweep(setups=not args.only_people, people=not args.only_setups)
    print(json.dumps(res, indent=1))
    return 0 if all(r["ok"] for r in res["rows"]) else 1


if __name__ == "__main__":
    sys.exit(main())
