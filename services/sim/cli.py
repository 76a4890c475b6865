"""``eldercare sim …``: render scenarios to files, list the scenario library."""
from __future__ import annotations

import sys
import time

from .scenario import ScenarioError, library, load_scenario


def _render(args) -> int:
    from .export import render_scenario

    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"{exc.source}: invalid scenario:", file=sys.stderr)
        for line in exc.errors:
            print(f"  {line}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        summary = render_scenario(scenario, args.out, seed=args.seed, codec=args.codec, cameras=args.cameras, duration_s=args.duration)
    except ValueError as exc:
        print(f"eldercare sim render: {exc}", file=sys.stderr)
        return 2
    took = time.perf_counter() - start
    print(f"{scenario.name}: {summary.frames} frames x {len(summary.videos)} camera(s) in {took:.1f}s -> {summary.out_dir}")
    for cid, path in summary.videos.items():
        print(f"  {cid}: {path}")
    print(f"  site: {summary.site}\n  truth: {summary.truth}\n  events: {summary.events}")
    return 0


def _list(args) -> int:
    for name in library():
        s = load_scenario(name)
        print(f"{name:20s} {s.duration_s:6.0f}s {len(s.people)} person(s) {len(s.camera_ids)} cam(s)  {s.description}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("sim", help="simulated scenarios: virtual cameras with exact ground truth")
    ssub = p.add_subparsers(dest="sim_command", metavar="ACTION", required=True)
    r = ssub.add_parser("render", help="write one video per camera, calibrations, a site file and the ground truth")
    r.add_argument("scenario", metavar="SCENARIO", help="library name (see `eldercare sim list`) or a scenario YAML path")
    r.add_argument("out", metavar="OUT/", help="output directory (created)")
    r.add_argument("--seed", type=int, default=0, help="noise seed (default 0); the same seed gives the same frames")
    r.add_argument("--cameras", nargs="+", metavar="CAM", help="render only these cameras")
    r.add_argument("--duration", type=float, metavar="S", help="render only the first S seconds")
    r.add_argument("--codec", default="MJPG", choices=["MJPG", "FFV1", "mp4v"], help="video codec (default MJPG in .avi; FFV1 is lossless)")
    r.set_defaults(func=_render)
    ls = ssub.add_parser("list", help="list the scenario library")
    ls.set_defaults(func=_list)
