"""``eldercare replay``: a room's recorded camera files through capture -> tracker -> alarm.

Frame i of every camera is one instant, t = i / fps.  Writes ``tracks.jsonl`` (one line per
iteration) and ``alarms.jsonl`` (one line per alarm state change); see docs/FORMATS.md.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..capture.sources import SourceError, open_source
from ..common.config import Site
from .pipeline import RoomPipeline

NO_SIGNAL_LEVEL = 4  # a frame whose brightest pixel is this dark is "no signal" (a dead camera's black frames)


class Progress:
    def __init__(self, total: int | None, stream=sys.stderr):
        self.total, self.stream, self.start, self.last = total, stream, time.monotonic(), 0.0

    def update(self, i: int, final: bool = False) -> None:
        now = time.monotonic()
        if not final and now - self.last < 0.5:
            return
        self.last = now
        rate = i / max(now - self.start, 1e-9)
        if self.total:
            done = int(30 * i / self.total)
            bar = "#" * done + "-" * (30 - done)
            msg = f"\rreplay [{bar}] {i}/{self.total} frames ({rate:.0f} frames/s)"
        else:
            msg = f"\rreplay {i} frames ({rate:.0f} frames/s)"
        self.stream.write(msg + ("\n" if final else ""))
        self.stream.flush()


def replay(site: Site, room_id: str, out_dir: str | Path, seed: int = 0, max_frames: int | None = None,
           progress: bool = True) -> dict:
    """Run the room's cameras (file sources) in lockstep; returns a summary."""
    room = site.room(room_id)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sources = {}
    try:
        for cam in room.cameras:
            try:
                sources[cam.id] = open_source(cam.source, fps=cam.fps, realtime=False, loop=False, base_dir=site._base_dir)
            except SourceError as exc:
                raise SystemExit(f"replay: room {room_id}, camera {cam.id}: {exc}") from None
        fps = room.cameras[0].fps
        total = _frame_count(sources, max_frames)
        pipe = RoomPipeline(site, room_id, seed=seed)
        bar = Progress(total) if progress else None
        n_alarms = 0
        i = 0
        with open(out / "tracks.jsonl", "w") as ft, open(out / "alarms.jsonl", "w") as fa:
            while max_frames is None or i < max_frames:
                frames = {cid: src.read() for cid, src in sources.items()}
                if all(f is None for f in frames.values()):
                    break
                frames = {cid: (None if f is None or int(f.max()) <= NO_SIGNAL_LEVEL else f) for cid, f in frames.items()}
                t = i / fps
                res = pipe.step(t, frames)
                ft.write(json.dumps({"t": round(t, 4), "tracks": [tr.to_dict() for tr in res.tracker.tracks]}) + "\n")
                for change in res.alarms:
                    fa.write(json.dumps(change.to_json()) + "\n")
                    fa.flush()  # an alarm is on disk before anything else happens
                    n_alarms += 1
                i += 1
                if bar:
                    bar.update(i)
        if bar:
            bar.update(i, final=True)
        return {"frames": i, "seconds": round(i / fps, 3), "alarm_changes": n_alarms, "out": str(out)}
    finally:
        for src in sources.values():
            src.close()


def _frame_count(sources: dict, max_frames: int | None) -> int | None:
    counts = []
    for src in sources.values():
        cap = getattr(src, "cap", None)
        if cap is not None:
            import cv2

            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            if n > 0:
                counts.append(n)
    n = max(counts) if counts else None
    if max_frames is not None:
        n = min(n, max_frames) if n else max_frames
    return n


class FormatError(ValueError):
    """A JSON-lines file that is not in the format asked for: the message names the file, the line and the format."""


TRUTH_FORMAT = ('the simulator\'s truth.jsonl: one object per frame, {"t": 8.0, "people": [{"id": "anna", "torso": [x, y, z], '
                '"in_room": true, ...}]} (docs/FORMATS.md)')
TRACKS_FORMAT = 'a replay\'s tracks.jsonl: one object per iteration, {"t": 8.0, "tracks": [{"id": 1, "x": ..., "y": ..., "z": ...}]} (docs/FORMATS.md)'


def read_jsonl(path: str | Path) -> list[dict]:
    rows = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            if line.strip():
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError as exc:
                    raise FormatError(f"{path} line {n}: not JSON ({exc.msg})") from None
    return rows


def _check_rows(rows: list, path: str | Path, key: str, item: tuple[str, ...], fmt: str) -> None:
    """Every row an object with a numeric ``t`` and a list ``key`` of objects that have the ``item`` fields."""
    for n, row in enumerate(rows, 1):
        ok = isinstance(row, dict) and isinstance(row.get("t"), (int, float)) and isinstance(row.get(key), list)
        bad = None if ok else f"no numeric 't' and list '{key}'"
        for it in row.get(key, []) if ok else []:
            missing = [k for k in item if not isinstance(it, dict) or k not in it]
            if missing:
                bad = f"an entry of '{key}' without {', '.join(repr(k) for k in missing)}"
                break
            if "torso" in item and not (isinstance(it["torso"], list) and len(it["torso"]) == 3
                                        and all(isinstance(v, (int, float)) for v in it["torso"])):
                bad = "a 'torso' that is not [x, y, z]"
                break
        if bad:
            raise FormatError(f"{path} line {n}: {bad}; expected {fmt}")


def evaluate_run(run_dir: str | Path, truth_path: str | Path, gate_m: float = 0.75) -> dict:
    """Score a replay's tracks.jsonl against a simulator truth.jsonl (same frame rate).

    FormatError (naming the file, the line and the expected format) when either is not what it should be.
    """
    from .evaluate import Evaluator

    tracks = read_jsonl(Path(run_dir) / "tracks.jsonl")
    truth = read_jsonl(truth_path)
    _check_rows(truth, truth_path, "people", ("id", "torso"), TRUTH_FORMAT)
    _check_rows(tracks, Path(run_dir) / "tracks.jsonl", "tracks", ("id", "x", "y", "z"), TRACKS_FORMAT)
    if len(tracks) != len(truth):
        n = min(len(tracks), len(truth))
        tracks, truth = tracks[:n], truth[:n]
    ev = Evaluator(gate_m=gate_m)
    for tr, gt in zip(tracks, truth):
        ev.add(tr["t"], tr["tracks"], gt["people"])
    summary = ev.score.summary()
    summary["alarms"] = read_jsonl(Path(run_dir) / "alarms.jsonl") if (Path(run_dir) / "alarms.jsonl").exists() else []
    return summary

