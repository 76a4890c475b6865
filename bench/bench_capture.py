"""Capture: ms per frame, file streams per core, bus bytes per second per camera.

    .venv/bin/python bench/bench_capture.py [--frames 300]

Everything runs on ONE core: the process is pinned to one CPU (``os.sched_setaffinity``) and
OpenCV to one thread (``cv2.setNumThreads(1)``).  Frames come from the simulator's ``walk``
scenario (a person walking through a furnished room, sensor noise), rendered beforehand so the
renderer is not timed.

1. processing + compression: ``CaptureCore.process`` (resize, motion, HSV, cell histograms, one
   race colour mask and ROI histogram) + ``Masks.from_frame`` + ``encode``, at processing
   resolutions of 160x120, 320x240, 480x360 and 640x480 (``PROCESSING_SIZES``; the 320x240
   renders are resized, so the larger sizes carry upscaled detail).  Target <= 1.5 ms at 320x240.
2. file streams: a 15 fps video file (MJPG in AVI, written here) at a camera's native size
   (``SOURCE_SIZES``: 640x480, 1280x720, 1920x1080) decoded by the ``file://`` source as fast as
   possible and processed 320 wide (320x240, or 320x180 for 16:9: the capture resizes every frame
   to the processing size);
   streams one core sustains = frames per second / 15.  Target >= 8 at 640x480.
3. bus bytes per second of one camera: the encoded Masks messages of the scenario at 320x240,
   15 fps, with one race's colour model applied.  Target <= 30 KB/s.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.capture.core import CaptureCore  # noqa: E402
from services.capture.sources import open_source  # noqa: E402
from services.common.colour import boxes_from_hist  # noqa: E402
from services.common.config.capture import CaptureParams  # noqa: E402
from services.common.messages import encode  # noqa: E402
from services.common.schema import ColourModel, Masks  # noqa: E402
from services.sim.scenario import load_scenario  # noqa: E402
from services.sim.world import Simulation  # noqa: E402

FPS = 15.0
PROCESSING_SIZES = ((160, 120), (320, 240), (480, 360), (640, 480))
SOURCE_SIZES = ((640, 480), (1280, 720), (1920, 1080))


def one_core() -> None:
    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def render(n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    sim = Simulation(load_scenario("walk"), seed=0)
    return [(r.image, r.labels) for r in (sim.render("cam1", i) for i in range(n))]


def race_model(frames, size) -> ColourModel:
    """The walker's colour learnt as the tracker would (cell histograms of the first frames)."""
    core = CaptureCore(CaptureParams(), "cam1", size)
    hist = np.zeros(32)
    for i, (img, _) in enumerate(frames[:60]):
        hist += core.process(cv2.resize(img, size), i / FPS, i).cell_hist.reshape(-1, 32).sum(axis=0)
    return ColourModel(1, boxes_from_hist(hist))


def run_core(frames, size, model: ColourModel, timed: bool = True) -> tuple[list[float], list[int]]:
    core = CaptureCore(CaptureParams(), "cam1", size)
    imgs = [cv2.resize(img, size, interpolation=cv2.INTER_LINEAR) if img.shape[1] != size[0] else img for img, _ in frames]
    sx = size[0] / frames[0][0].shape[1]
    times, sizes = [], []
    for i, img in enumerate(imgs):
        ys, xs = np.nonzero(frames[i][1])
        model.roi["cam1"] = (int(xs.min() * sx), int(ys.min() * sx), int(xs.max() * sx) + 1, int(ys.max() * sx) + 1) if len(xs) else (0, 0, 1, 1)
        t0 = time.perf_counter()
        payload = encode(Masks.from_frame(core.process(img, i / FPS, i, [model]), "living", src="capture/living.cam1"))
        times.append(time.perf_counter() - t0)
        sizes.append(len(payload))
    return times, sizes


def processing_size(source: tuple[int, int]) -> tuple[int, int]:
    """320 wide at the source's aspect ratio (a 16:9 camera is processed at 320x180, as its site entry would say)."""
    return 320, int(round(320 * source[1] / source[0]))


def file_streams(frames, seconds: float = 10.0, size: tuple[int, int] = (640, 480)) -> tuple[float, float]:
    """-> (frames per second decoded + processed on one core, streams of 15 fps that makes)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"walk-{size[0]}x{size[1]}.avi"
        out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, size)
        for img, _ in frames:
            out.write(cv2.resize(img, size))
        out.release()
        src = open_source(str(path), fps=FPS, realtime=False, loop=True)
        core = CaptureCore(CaptureParams(), "cam1", processing_size(size))
        n, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            img = src.read()
            encode(Masks.from_frame(core.process(img, n / FPS, n), "living"))
            n += 1
        rate = n / (time.perf_counter() - start)
        src.close()
    return rate, rate / FPS


def measure(n_frames: int = 300, stream_seconds: float = 10.0) -> dict:
    """Every number of this benchmark as a dict (times in ms, bytes per message and per second)."""
    one_core()
    frames = render(n_frames)
    skip = int(5 * FPS)  # past the 4 s background bootstrap (its one-off median is timed in the max)
    out: dict = {"frames": n_frames, "timed_from_frame": skip, "processing": {}}
    for size in PROCESSING_SIZES:
        model = race_model(frames, size)
        times, sizes = run_core(frames, size, model)
        t = np.array(times[skip:]) * 1000
        out["processing"][f"{size[0]}x{size[1]}"] = {
            "mean_ms": round(float(t.mean()), 3), "median_ms": round(float(np.median(t)), 3),
            "p95_ms": round(float(np.percentile(t, 95)), 3), "max_ms": round(max(times) * 1000, 2)}
        if size == (320, 240):
            msg = statistics.mean(sizes[skip:])
            out["bus"] = {"bytes_per_message": round(msg), "bytes_per_s": round(msg * FPS), "fps": FPS}
    out["file_streams"] = {}
    for size in SOURCE_SIZES:
        rate, streams = file_streams(frames, stream_seconds, size)
        out["file_streams"][f"{size[0]}x{size[1]}"] = {"frames_per_s": round(rate), "streams_15fps": round(streams, 1), "seconds": stream_seconds}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=300, help="frames of the walk scenario (default 300 = 20 s)")
    args = ap.parse_args()
    r = measure(args.frames)
    for size, t in r["processing"].items():
        print(f"processing + compression at {size}: mean {t['mean_ms']:.3f} ms, median {t['median_ms']:.3f} ms, "
              f"p95 {t['p95_ms']:.3f} ms, max over all frames {t['max_ms']:.2f} ms")
    b = r["bus"]
    print(f"bus bytes per camera at 320x240@15 fps (motion + histograms + 1 race mask + header): "
          f"{b['bytes_per_message']:.0f} B/message, {b['bytes_per_s'] / 1000:.1f} KB/s")
    for size, f in r["file_streams"].items():
        print(f"{size} MJPG file decoded + processed 320 wide: {f['frames_per_s']:.0f} frames/s on one core = {f['streams_15fps']:.1f} streams of 15 fps")


if __name__ == "__main__":
    main()
