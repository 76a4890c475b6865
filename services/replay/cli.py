"""``eldercare replay`` and ``eldercare eval``."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ..common.cli import load_site_or_exit


def _replay(args) -> int:
    from .run import replay

    site = load_site_or_exit(args.site)
    try:
        room = args.room or (site.rooms[0].id if len(site.rooms) == 1 else None)
        if room is None:
            raise SystemExit(f"eldercare replay: the site has {len(site.rooms)} rooms; choose one with --room ({', '.join(r.id for r in site.rooms)})")
        site.room(room)
    except KeyError as exc:
        raise SystemExit(f"eldercare replay: {exc.args[0]}")
    summary = replay(site, room, args.out, seed=args.seed, max_frames=args.max_frames, progress=not args.quiet)
    print(json.dumps(summary))
    return 0


def _eval(args) -> int:
    from .run import FormatError, evaluate_run

    truth = args.truth or str(Path(args.run) / "truth.jsonl")
    if not Path(truth).is_file():
        raise SystemExit(f"eldercare eval: no ground truth at {truth} (give --truth)")
    if not (Path(args.run) / "tracks.jsonl").is_file():
        raise SystemExit(f"eldercare eval: no {Path(args.run) / 'tracks.jsonl'} (RUN_DIR is the --out of `eldercare replay`)")
    try:
        summary = evaluate_run(args.run, truth, gate_m=args.gate)
    except FormatError as exc:
        print(f"eldercare eval: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(summary, indent=2)
    (Path(args.run) / "eval.json").write_text(text)
    print(text)
    return 0


def register(sub) -> None:
    p = sub.add_parser("replay", help="run capture -> tracker -> alarm offline on a room's recorded camera files")
    p.add_argument("site", metavar="SITE.yaml")
    p.add_argument("--room", help="room id (default: the only room)")
    p.add_argument("--out", required=True, metavar="DIR", help="where tracks.jsonl and alarms.jsonl go")
    p.add_argument("--seed", type=int, default=0, help="random seed of the tracker")
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_replay)

    e = sub.add_parser("eval", help="score a replay against simulator ground truth (3D error, identity switches, coverage, false tracks)")
    e.add_argument("run", metavar="RUN_DIR", help="a replay's output directory")
    e.add_argument("--truth", help="truth.jsonl from `eldercare sim render` (default: RUN_DIR/truth.jsonl)")
    e.add_argument("--gate", type=float, default=0.75, help="largest distance (m) at which a track can match a person")
    e.set_defaults(func=_eval)
