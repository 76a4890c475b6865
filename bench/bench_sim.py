"""Simulator speed: frames per second of one camera, one core.

    .venv/bin/python bench/bench_sim.py [--scenario cross-2] [--frames 300] [--camera cam1]

Renders frames of one camera in a loop (images with noise; ground truth off unless --truth)
and prints frames/s of wall time and of CPU time (the latter is robust to a busy machine).  The static room is pre-rendered before timing starts.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402

from services.sim.world import Simulation  # noqa: E402


def measure(scenario: str = "cross-2", camera: str = "cam1", n_frames: int = 300, start: float = 2.0, truth: bool = False) -> dict:
    """Frames per second of one simulated camera (wall and process CPU time)."""
    cv2.setNumThreads(1)
    sim = Simulation(scenario)
    for cid in sim.camera_ids:
        sim.render(cid, 0)  # pre-render the static rooms
    first = int(start * sim.fps)
    frames = range(first, min(first + n_frames, sim.frame_count()))
    t0, cpu = time.perf_counter(), time.process_time()
    for i in frames:
        sim.render(camera, i)
        if truth:
            sim.truth(i)
    took, cpu = time.perf_counter() - t0, time.process_time() - cpu
    cam = sim.camera(camera)
    people = sum(p.present for p in sim._pose_cache(frames[-1]))
    return {"scenario": scenario, "camera": camera, "size": f"{cam.width}x{cam.height}", "people": people,
            "frames": len(frames), "truth": truth, "wall_s": round(took, 3), "fps_wall": round(len(frames) / took),
            "fps_cpu": round(len(frames) / cpu)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="cross-2")
    ap.add_argument("--camera", default="cam1")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--start", type=float, default=2.0, help="first frame's time (s)")
    ap.add_argument("--truth", action="store_true", help="also compute the ground truth of every frame (all cameras)")
    args = ap.parse_args()
    r = measure(args.scenario, args.camera, args.frames, args.start, args.truth)
    print(f"{r['scenario']} {r['camera']} {r['size']}, {r['people']} people in view: "
          f"{r['frames']} frames in {r['wall_s']:.2f}s wall = {r['fps_wall']} frames/s, "
          f"{r['fps_cpu']} frames/s of CPU time{' (with truth)' if r['truth'] else ''}")


if __name__ == "__main__":
    main()
