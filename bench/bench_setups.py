"""The guarantee where the library does not go: falls and lying down under camera setups and people
the scenario library does not have, and restarts with someone in the room under them (bench/variants.py).

Each run is a library scenario through capture, the tracker and the alarm engine (dwell 10 s, as
in quick mode), scored by the one thing the product promises: a fall scenario gets a confirmed
fall alarm at or after the faller reached the floor, any other scenario none. Also the median 3D
error and the share of frames each person is tracked, scored as the accuracy table is (one-to-one
matching within 0.75 m; the first 2 s not scored).

Restarts (``restarts``): each restart row of the accuracy table (``SCENARIO@S``, bench/accuracy.py)
under some of those setups and people, run to the end of its scene and judged by issue 24's bounds:
no ghost or phantom track published for more than 2 s, no fall alarm (no restart scene has a fall),
duplicate tracks 1 s at most in all.

    .venv/bin/python bench/bench_setups.py                       # every setup and person variant
    .venv/bin/python bench/bench_setups.py --only-setups
    .venv/bin/python bench/bench_setups.py --restarts            # the restart rows under variants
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
from bench.accuracy import QUICK_DWELL_OVERRIDE, QUICK_DWELL_S, RESTARTS, SCENARIO_CAPTURE, restart_of  # noqa: E402
from bench.baselines.common import Scene, fall_alarms, score  # noqa: E402

DWELL_S = 10.0
WARMUP_S = 2.0
AFTER_FLOOR_S = DWELL_S + 4.0  # a fall scenario runs to this long after the floor
NO_FALL_S = 40.0  # the others: this long (lie-bed: lying from 5 s, for 35 s of it)
SCENES = ("fall-forward", "fall-sideways", "fall-backward", "lie-bed", "walk")
SETUPS = ("four corners", "three cameras", "two, one wall", "two, facing", "640x480", "2.0 m, 70°", "JPEG 40, noise 6", "noise 6")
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

# restart rows: variant -> (camera setup, change to the scene's first person: the one whose ghost it is)
RESTART_VARIANTS = {
    "three cameras": ("three cameras", None),
    "sensor noise 6": ("noise 6", None),
    "JPEG 40, noise 6": ("JPEG 40, noise 6", None),
    "1.50 m": ("four corners", {"height": 1.5}),
    "1.92 m, broad": ("four corners", {"height": 1.92, "build": 1.3}),
    "clothes in the room's colours": ("four corners", PEOPLE["clothes in the room's colours"]),
}
MAX_PHANTOM_S = 2.0  # issue 24: a ghost is healed, or never published, within 2 s
MAX_DUPLICATE_S = 1.0  # issue 24: no duplicate track for more than 1 s in all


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


def keeps_bounds(phantom_s: float, duplicate_s: float, expect_fall: bool, confirmed: list[float]) -> bool:
    """Issue 24's bounds for a restart row: no phantom over 2 s, duplicates 1 s at most, and a fall alarm
    exactly when the scene has a fall."""
    return phantom_s <= MAX_PHANTOM_S and duplicate_s <= MAX_DUPLICATE_S and (bool(confirmed) if expect_fall else not confirmed)


def run_restart(name: str, variant: str, seed: int = 0) -> dict:
    """Restart row ``name`` (``SCENARIO@S``) under ``variant``, to the end of its scene, scored as the
    accuracy table scores it (from 2 s after the start)."""
    cv2.setNumThreads(1)
    t0 = time.perf_counter()
    setup, person = RESTART_VARIANTS[variant]
    base, start_s = restart_of(name)
    with tempfile.TemporaryDirectory() as tmp:
        scene = Scene(variants.write(base, Path(tmp), setup, person), seed=seed, tracker="ours", alarms=True,
                      rules={"fall": {"dwell_s": QUICK_DWELL_OVERRIDE.get(base, QUICK_DWELL_S)}}, capture=SCENARIO_CAPTURE.get(base))
    alarms, steps = [], []
    for f in scene.frames(scene.sim.scenario.duration_s, start_s=start_s):
        alarms += f.alarms
        steps.append((f.t, [tr.to_dict() for tr in f.tracker.tracks], f.truth))
    s = score(steps, warmup_s=start_s + WARMUP_S)
    confirmed = [round(float(a["t"]), 2) for a in fall_alarms(alarms)]
    expect = bool(scene.sim.scenario.expect.fall_alarm)
    phantom, duplicate = float(s.get("longest_phantom_s") or 0.0), float(s.get("duplicate_track_s") or 0.0)
    ok = keeps_bounds(phantom, duplicate, expect, confirmed)
    tracked = list(s["tracked_fraction"].values())
    return {"scenario": name, "variant": variant, "seed": seed, "ok": ok, "expect_fall": expect, "confirmed_t": confirmed,
            "longest_phantom_s": round(phantom, 2), "duplicate_track_s": round(duplicate, 2),
            "median_error_m": None if np.isnan(s["median_error_m"]) else s["median_error_m"],
            "p95_error_m": None if np.isnan(s["p95_error_m"]) else s["p95_error_m"],
            "tracked_fraction": round(float(np.mean(tracked)), 4) if tracked else None,
            "wall_s": round(time.perf_counter() - t0, 1)}


def restarts(names: tuple[str, ...] = RESTARTS, seeds: tuple[int, ...] = (0,)) -> dict:
    rows = [run_restart(name, variant, seed) for name in names for variant in RESTART_VARIANTS for seed in seeds]
    return {"max_phantom_s": MAX_PHANTOM_S, "max_duplicate_s": MAX_DUPLICATE_S, "rows": rows}


def sweep(setups: bool = True, people: bool = True) -> dict:
    rows = []
    if setups:
        rows += [{"variant": "cameras", **run_one(name, setup)} for setup in SETUPS for name in SCENES]
    if people:
        rows += [{"variant": "person", "person": label, **run_one("fall-forward", person=change)} for label, change in PEOPLE.items()]
    return {"dwell_s": DWELL_S, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only-setups", action="store_true")
    ap.add_argument("--only-people", action="store_true")
    ap.add_argument("--restarts", action="store_true", help="the restart rows under variants instead")
    args = ap.parse_args(argv)
    res = restarts() if args.restarts else sweep(setups=not args.only_people, people=not args.only_setups)
    print(json.dumps(res, indent=1))
    return 0 if all(r["ok"] for r in res["rows"]) else 1


if __name__ == "__main__":
    sys.exit(main())
