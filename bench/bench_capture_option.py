"""The quick accuracy windows with capture parameters changed, beside the defaults.

    .venv/bin/python bench/bench_capture_option.py '{"ghost_edge_ratio": 0.0}' [--workers 2] [scenario ...]

Each scenario of bench/run.py's quick windows (seed 0) through the pipeline of the accuracy
benchmark (bench/baselines/common.py Scene: capture -> our tracker), once with the defaults
(and the scenario's own capture settings) and once with the given parameters on top; prints a
markdown table of median / p95 error, identity switches, mean tracked and the longest phantom,
and writes bench/results/capture_option.json for docs/BENCHMARKS.md (bench/report.py).  For
trying a capture option before it becomes a default, or a default against its old value.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from multiprocessing import get_context
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.baselines.common import Scene, score  # noqa: E402
from bench.report import option_cell  # noqa: E402
from bench.accuracy import QUICK_SECONDS, SCENARIO_CAPTURE, _summary, now  # noqa: E402
from bench.run import RESULTS, machine  # noqa: E402


def one(job: tuple[str, dict, float]) -> tuple[str, str, dict]:
    import cv2

    cv2.setNumThreads(1)
    name, extra, seconds = job
    capture = {**(SCENARIO_CAPTURE.get(name) or {}), **extra}
    scene = Scene(name, seed=0, tracker="ours", capture=capture or None)
    steps = [(f.t, [tr.to_dict() for tr in f.tracker.tracks], f.truth) for f in scene.frames(seconds)]
    return name, json.dumps(extra, sort_keys=True), _summary(score(steps))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("capture", help='capture parameters as JSON, e.g. \'{"ghost_edge_ratio": 0.0}\'')
    ap.add_argument("scenarios", nargs="*", help="default: every quick-window scenario")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seconds", type=float, help="score this many seconds of every scenario instead of its quick window")
    ap.add_argument("--out", type=Path, default=RESULTS / "capture_option.json",
                    help="result file for bench/report.py (docs/BENCHMARKS.md); default bench/results/capture_option.json")
    a = ap.parse_args(argv)
    try:
        extra = json.loads(a.capture)
        assert isinstance(extra, dict)
    except (ValueError, AssertionError):
        ap.error(f"capture must be a JSON object of capture parameters, got {a.capture!r}")
    names = a.scenarios or list(QUICK_SECONDS)
    unknown = [n for n in names if n not in QUICK_SECONDS]
    if unknown:
        ap.error(f"not a quick-window scenario: {', '.join(unknown)} (known: {', '.join(QUICK_SECONDS)})")
    if a.seconds is not None and a.seconds <= 2.0:
        ap.error(f"--seconds must be over 2 (the first 2 s are not scored), got {a.seconds:g}")
    window = {n: a.seconds or QUICK_SECONDS[n] for n in names}
    jobs = [(n, e, window[n]) for n in names for e in ({}, extra)]
    t0 = time.perf_counter()
    if a.workers <= 1:
        res = {(n, k): s for n, k, s in map(one, jobs)}
    else:  # spawned, not forked: a fork of a process with threads running (zenoh, OpenCV) can hang
        with get_context("spawn").Pool(a.workers) as pool:
            res = {(n, k): s for n, k, s in pool.imap_unordered(one, jobs)}
    key = json.dumps(extra, sort_keys=True)
    rows = [{"scenario": n, "seconds": window[n], "defaults": res[(n, "{}")], "option": res[(n, key)]} for n in names]
    command = " ".join([".venv/bin/python bench/bench_capture_option.py", shlex.quote(a.capture), *a.scenarios,
                        *(["--seconds", f"{a.seconds:g}"] if a.seconds else [])])
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps({"section": "capture_option", "mode": "quick", "command": command, "date": now(), "machine": machine(),
                                 "ok": True, "wall_s": round(time.perf_counter() - t0, 1),
                                 "results": {"capture": extra, "rows": rows}}, indent=1))
    print(f"| scenario | defaults | with {key} |\n|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {option_cell(r['defaults'])} | {option_cell(r['option'])} |")
    print("\ncells: median / p95 (cm) / identity switches / mean tracked / longest phantom")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
