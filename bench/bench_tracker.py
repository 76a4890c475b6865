"""Tracker benchmarks: iterations per second, and accuracy on simulated scenarios.

    .venv/bin/python bench/bench_tracker.py speed              # table: people 1-5 x cameras 2-8
    .venv/bin/python bench/bench_tracker.py accuracy [NAMES]   # full scenarios through capture + tracker

Speed: one core (OpenBLAS and OpenCV pinned to one thread), 320x240 masks of upright people
(cylinders of 0.2 m radius projected into every camera), cameras on a circle round a 5 x 4 m
room looking at its middle; the races are born and settled first, then `iterations` iterations
of the evolutive algorithm (explorers + races, all operators) are timed.  "per frame" is the
extra cost paid once per new set of masks (integral images, abduction rays, height probe,
colour learning).

Accuracy: each scenario is rendered by the simulator (4 cameras, 320x240, 15 fps), goes through
the real capture and tracker cores in lockstep (eldercare replay's pipeline) and is scored with
services.replay.evaluate against the torso centre of every person.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.common.camera import Camera  # noqa: E402
from services.common.config import TrackerParams, site_from_dict  # noqa: E402
from services.common.schema import HIST_LEN, MaskFrame  # noqa: E402
from services.tracker.core import TrackerCore  # noqa: E402

W, D, H = 5.0, 4.0, 2.6
PEOPLE = [(1.0, 1.0), (4.0, 1.0), (2.5, 3.0), (1.0, 3.2), (4.0, 3.2)]


def rig(n: int) -> dict[str, Camera]:
    cams = {}
    for i in range(n):
        a = 2 * np.pi * i / n + np.pi / 4
        pos = [W / 2 + 2.45 * np.cos(a), D / 2 + 1.95 * np.sin(a), 2.4]
        cams[f"c{i}"] = Camera.look_at(pos, [W / 2, D / 2, 0.8], 320, 240, hfov_deg=90)
    return cams


def masks(people: list[tuple[float, float]], cams: dict[str, Camera]) -> dict[str, MaskFrame]:
    rng = np.random.default_rng(0)
    out = {}
    for cid, cam in cams.items():
        m = np.zeros((cam.height, cam.width), np.uint8)
        for x, y in people:
            a = rng.uniform(0, 2 * np.pi, 4000)
            r = 0.2 * np.sqrt(rng.uniform(0, 1, 4000))
            pts = np.column_stack([x + r * np.cos(a), y + r * np.sin(a), rng.uniform(0, 1.7, 4000)])
            p = cam.project(pts)
            uv = np.rint(p.uv[p.in_image]).astype(int)
            m[uv[:, 1], uv[:, 0]] = 1
        m = cv2.dilate(m, np.ones((3, 3), np.uint8))
        out[cid] = MaskFrame(cid, 0.0, 0, m.astype(bool), np.zeros((6, 8, HIST_LEN), np.uint16))
    return out


def room(cams: dict[str, Camera]):
    doc = {"site": "bench", "rooms": [{"id": "r", "bounds": {"min": [0, 0, 0], "max": [W, D, H]}, "cameras": [
        {"id": cid, "source": "sim://x", "calibration": {"K": c.K.tolist(), "dist": [], "rvec": c.rvec.tolist(),
                                                          "tvec": c.tvec.tolist(), "image_size": [c.width, c.height]}}
        for cid, c in cams.items()]}]}
    return site_from_dict(doc).rooms[0]


def settle_and_time(step, iterate, frames: dict[str, MaskFrame], iterations: int, settle_steps: int = 45) -> tuple[float, float]:
    """Step a tracker ``settle_steps`` times on ``frames`` (races are born and confirmed), then
    time ``iterations`` calls of ``iterate(t)``: -> (iterations per second, the clock reached)."""
    t = 0.0
    for _ in range(settle_steps):
        t += 1 / 15
        step(t, frames)
    t0 = time.perf_counter()
    for _ in range(iterations):
        t += 1 / 15
        iterate(t)
    return iterations / (time.perf_counter() - t0), t


def speed(people: int, cameras: int, iterations: int = 2000) -> dict:
    cams = rig(cameras)
    frames = masks(PEOPLE[:people], cams)
    core = TrackerCore(room(cams), cams, TrackerParams(seed=1))
    it_s, t = settle_and_time(core.step, core._iterate, frames, iterations)
    n = 100
    t0 = time.perf_counter()
    for _ in range(n):
        t += 1 / 15
        core.step(t, frames)
    step_ms = (time.perf_counter() - t0) / n * 1000
    per_frame = step_ms - 1000 / it_s
    return {"people": people, "cameras": cameras, "races": len(core.races), "iterations_per_s": round(it_s),
            "step_ms": round(step_ms, 2), "per_frame_ms": round(per_frame, 2)}


def accuracy(name: str, seed: int = 0) -> dict:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from helpers.simrun import run_scenario

    t0 = time.perf_counter()
    run = run_scenario(name, seed=seed)
    s = run.summary
    s["scenario"] = name
    s["seconds"] = round(run.steps[-1][0], 1) if run.steps else 0
    s["wall_s"] = round(time.perf_counter() - t0, 1)
    return s


def main() -> None:
    cv2.setNumThreads(1)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    sp = sub.add_parser("speed")
    sp.add_argument("--iterations", type=int, default=2000)
    sp.add_argument("--people", type=int, nargs="*", default=[1, 2, 3, 4, 5])
    sp.add_argument("--cameras", type=int, nargs="*", default=[2, 4, 6, 8])
    ac = sub.add_parser("accuracy")
    ac.add_argument("names", nargs="*", default=["walk", "cross-2", "cross-3", "camera-failure", "lights-off-on",
                                                  "empty-room-drift", "fall-forward", "sit-sofa-5min"])
    args = ap.parse_args()
    if args.what == "speed":
        print("| people | cameras | races | iterations/s | step (ms) | per frame (ms) |")
        print("|---|---|---|---|---|---|")
        for c in args.cameras:
            for p in args.people:
                r = speed(p, c, args.iterations)
                print(f"| {r['people']} | {r['cameras']} | {r['races']} | {r['iterations_per_s']} | {r['step_ms']} | {r['per_frame_ms']} |", flush=True)
    else:
        for name in args.names:
            s = accuracy(name)
            keep = ("scenario", "seconds", "median_error_m", "p95_error_m", "median_xy_error_m", "median_z_bias_m",
                    "tracked_fraction", "identity_switches", "longest_false_track_s", "track_z_by_posture", "wall_s")
            print(json.dumps({k: s[k] for k in keep}), flush=True)


if __name__ == "__main__":
    main()
