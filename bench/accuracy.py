"""The accuracy harness: each scenario of the library (and its restart rows) through capture, the tracker
and the alarm engine, scored against the simulator's truth, with the baselines on the very same masks.

The code that decides an accuracy row's numbers lives here and under the packages of
``bench/code_version.py``'s CODE_PATHS (this file among them), not in ``bench/run.py``, so that a
change to another benchmark does not mark the rows stale.
"""
from __future__ import annotations

import datetime as _dt
import json
import time
import traceback
from pathlib import Path

import cv2
import numpy as np

from bench import code_version

ROOT = Path(__file__).resolve().parents[1]
TRACES = ROOT / "bench" / "results" / "traces"

QUICK_DWELL_S = 10.0
# quick mode: scenario -> seconds (from the start) that cover what matters in it
QUICK_SECONDS = {
    "walk": 20, "cross-2": 22, "cross-3": 25, "camera-failure": 20, "empty-room-drift": 30, "leave-room": 20,
    "lights-off-on": 30, "crouch-pickup": 25, "lie-bed": 45, "lie-sofa": 45, "night-ir": 25,
    "fall-forward": 20, "fall-backward": 20, "fall-sideways": 20, "fall-behind-sofa": 20, "fall-two-people": 22,
    "fall-getup": 36, "sit-armchair-getup": 75, "lie-sofa-high": 60,
    "stand-still-drift": 60, "sit-still-drift": 65, "two-still-drift": 60,  # still people through the light's drift: all of it
}
LONG_SCENARIOS = ("sit-sofa-5min", "day-in-the-flat")  # full mode only
# scenario -> dwell (s) in quick mode where 10 s does not fit the scene (fall-getup: up after 20 s on the floor)
QUICK_DWELL_OVERRIDE = {"fall-getup": 30.0}
# scenario -> capture parameters in both modes (sit-armchair-getup: the paper's beta of 4 min would
# take minutes to absorb the sitter; its test and this bench use 15 s)
SCENARIO_CAPTURE = {"sit-armchair-getup": {"beta_s": 15.0}}
TRACE_HZ = 5.0
# restarts with someone in the room: SCENARIO@S runs SCENARIO with the cameras (capture, tracker,
# alarm) starting at S s, so capture's first background holds whoever is there then, in the
# posture they have then (issue 24): seated (sit-armchair-getup: sits 3-43 s, then gets up and
# goes), lying in bed (lie-bed: lies 5-85 s), lying on the floor (fall-getup: on the floor
# 7-27 s, then up), standing (stand-restart-go: two people, one at a counter before the wall, one
# in the middle of the room, walk off at 14 and 22 s), lying on a high sofa (lie-sofa-high: lies 5-45 s, then sits up,
# stands and goes). Scored from 2 s after the start, the time capture takes to learn.
RESTARTS = ("sit-armchair-getup@15", "lie-bed@20", "fall-getup@12", "stand-restart-go@5", "lie-sofa-high@20")


def now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")


def library(mode: str) -> list[str]:
    from services.sim.scenario import library as names_of_library

    names = names_of_library()
    return [n for n in names if mode == "full" or n not in LONG_SCENARIOS] + list(RESTARTS)


def restart_of(name: str) -> tuple[str, float]:
    """``SCENARIO@S`` -> (SCENARIO, S); a plain name starts at 0."""
    base, sep, start = name.partition("@")
    return base, (float(start) if sep else 0.0)


def _summary(s: dict) -> dict:
    tracked = list(s["tracked_fraction"].values())
    return {"median_error_m": s["median_error_m"], "p95_error_m": s["p95_error_m"], "median_xy_error_m": s["median_xy_error_m"],
            "identity_switches": sum(s["identity_switches"].values()),
            "tracked_fraction": round(float(np.mean(tracked)), 4) if tracked else None,
            "false_track_s": s["false_track_s"], "longest_false_track_s": s["longest_false_track_s"],
            "duplicate_track_s": s.get("duplicate_track_s"), "longest_phantom_s": s.get("longest_phantom_s"),
            "track_z_by_posture": s["track_z_by_posture"]}


def _changes(changes: list[dict]) -> list[dict]:
    keep = ("t", "kind", "state", "alarm_id", "started", "track_id", "camera", "x", "y", "z")
    return [{k: (round(v, 3) if isinstance(v, float) else v) for k, v in c.items() if k in keep and v is not None} for c in changes]


def scenario_run(name: str, mode: str, seed: int = 0, seconds: float | None = None) -> dict:
    """One scenario through capture -> our tracker -> alarms, with the triangulation and the
    aspect-ratio baselines on the very masks our tracker got; scores, alarms and a trace."""
    from bench.baselines.aspect_ratio import AspectRatioFallDetector
    from bench.baselines.common import Scene, score
    from bench.baselines.triangulate import for_room

    cv2.setNumThreads(1)
    t0 = time.perf_counter()
    base, start_s = restart_of(name)
    dwell = 60.0 if mode == "full" else QUICK_DWELL_OVERRIDE.get(base, QUICK_DWELL_S)
    scene = Scene(base, seed=seed, tracker="ours", alarms=True, rules={"fall": {"dwell_s": dwell}},
                  capture=SCENARIO_CAPTURE.get(base))
    sim = scene.sim
    if seconds is None:  # a restart row runs to the end: the ghost shows when the one who was there goes
        seconds = sim.scenario.duration_s if mode == "full" or start_s else QUICK_SECONDS.get(base, 20)
    tri = for_room(scene.cameras, scene.room.bounds)
    ars = {c: AspectRatioFallDetector(c, room=scene.room.id, dwell_s=dwell) for c in sim.camera_ids}
    ours_steps, tri_steps, alarms, ar_changes = [], [], [], {c: [] for c in ars}
    trace, every, last = [], 1.0 / TRACE_HZ, -1e9
    for f in scene.frames(seconds, start_s=start_s):
        tracks = [tr.to_dict() for tr in f.tracker.tracks]
        tri_tracks = tri.step(f.t, f.masks)
        ours_steps.append((f.t, tracks, f.truth))
        tri_steps.append((f.t, tri_tracks, f.truth))
        alarms += f.alarms
        for c, d in ars.items():
            ar_changes[c] += d.step(f.t, f.masks.get(c))
        if f.t - last >= every - 1e-6:
            last = f.t
            trace.append({"t": round(f.t, 2),
                          "truth": [[p["id"], *[round(v, 3) for v in p["torso"]], p.get("posture", "")] for p in f.truth if p.get("in_room", True)],
                          "ours": [[tr["id"], round(tr["x"], 3), round(tr["y"], 3), round(tr["z"], 3)] for tr in tracks],
                          "tri": [[tr["id"], round(tr["x"], 3), round(tr["y"], 3), round(tr["z"], 3)] for tr in tri_tracks]})
    events = [e.to_dict() for e in sim.events() if start_s <= e.t <= seconds]
    expect = sim.scenario.expect.model_dump(exclude_none=True)
    bounds = scene.room.bounds
    TRACES.mkdir(parents=True, exist_ok=True)
    (TRACES / f"{name}.json").write_text(json.dumps({
        "scenario": name, "mode": mode, "seconds": seconds, "dwell_s": dwell,
        "bounds": {"min": list(bounds.min), "max": list(bounds.max)}, "events": events,
        "alarms": _changes(alarms), "trace": trace}, separators=(",", ":")))
    return {"scenario": name, "seed": seed, "mode": mode, "seconds": round(float(seconds), 1),
            "scenario_seconds": sim.scenario.duration_s, "dwell_s": dwell, "capture": SCENARIO_CAPTURE.get(base), "start_s": start_s,
            "people": len(sim.people), "expect": expect, "events": events,
            "ours": {**_summary(score(ours_steps, warmup_s=start_s + 2.0)), "alarms": _changes(alarms)},
            "triangulation": _summary(score(tri_steps, warmup_s=start_s + 2.0)),
            "aspect_ratio": {c: _changes(ch) for c, ch in ar_changes.items()},
            "wall_s": round(time.perf_counter() - t0, 1), "date": now(), "code": code_version.stamp()}


def accuracy(mode: str, scenarios: list[str] | None = None, seeds: list[int] | None = None,
             previous: dict | None = None) -> dict:
    """Every scenario of the library (or ``scenarios``); rows of a previous full run are kept
    for the scenarios this run does not cover."""
    names = scenarios or library(mode)
    seeds = seeds or [0]
    rows, errors = [], []
    for name in names:
        for seed in seeds:
            try:
                r = scenario_run(name, mode, seed)
                rows.append(r)
                print(f"  {name} seed {seed}: {r['wall_s']} s", flush=True)
            except Exception as e:  # noqa: BLE001 - recorded in the doc
                errors.append({"scenario": name, "seed": seed, "error": f"{type(e).__name__}: {e}",
                               "traceback": traceback.format_exc(limit=4)})
                print(f"  {name} seed {seed}: FAILED {e}", flush=True)
    done = {(r["scenario"], r["seed"]) for r in rows}
    kept = []
    for r in (previous or {}).get("rows", []):
        if r["scenario"] not in names and (r["scenario"], r["seed"]) not in done:
            kept.append({**r, "kept_from_earlier_run": True})
    return {"rows": rows + kept, "errors": errors}
