"""Per-scenario pictures from bench/results/traces/*.json into docs/bench/*.png (OpenCV drawing).

    .venv/bin/python bench/plots.py [NAMES]      # default: every trace

Left: top view of the room, ground truth torso paths (grey), our tracks (a colour per track id),
the triangulation baseline (thin, dotted).  Right: height over time, the same three, with the
fall alarm's states as bands (suspected yellow, confirmed red, cancelled / resolved green) and
the moment someone reached the floor as a vertical line.
"""
from __future__ import annotations

import json
import sys
from itertools import pairwise
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TRACES = ROOT / "bench" / "results" / "traces"
OUT = ROOT / "docs" / "bench"
QUICK = ("fall-forward", "fall-two-people", "cross-3", "lie-bed", "fall-getup", "day-in-the-flat")

W_TOP, W_T, H = 300, 560, 300
PAD = 30
PALETTE = [(200, 90, 30), (40, 160, 40), (180, 40, 180), (30, 140, 220), (120, 120, 0), (0, 90, 200), (150, 60, 90)]
BANDS = {"suspected": (120, 230, 250), "confirmed": (140, 140, 245), "cancelled": (170, 230, 170), "resolved": (170, 230, 170)}
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _colour(track_id: int) -> tuple[int, int, int]:
    return PALETTE[int(track_id) % len(PALETTE)]


def draw(doc: dict) -> np.ndarray:
    img = np.full((H + 2 * PAD, W_TOP + W_T + 3 * PAD, 3), 255, np.uint8)
    lo, hi = np.array(doc["bounds"]["min"], float), np.array(doc["bounds"]["max"], float)
    scale = min(W_TOP / (hi[0] - lo[0]), H / (hi[1] - lo[1]))

    def top(x: float, y: float) -> tuple[int, int]:  # y up
        return int(PAD + (x - lo[0]) * scale), int(PAD + H - (y - lo[1]) * scale)

    t_end = max(doc["seconds"], 1e-3)
    z_max = float(hi[2])
    x0 = W_TOP + 2 * PAD

    def tz(t: float, z: float) -> tuple[int, int]:
        return int(x0 + t / t_end * W_T), int(PAD + H - min(max(z, 0.0), z_max) / z_max * H)

    # alarm bands (behind everything on the right)
    alarms = [a for a in doc["alarms"] if a["kind"] == "fall"]
    by_id: dict[str, list[dict]] = {}
    for a in alarms:
        by_id.setdefault(a["alarm_id"], []).append(a)
    for changes in by_id.values():
        changes.sort(key=lambda a: a["t"])
        for a, b in zip(changes, changes[1:] + [None]):
            if a["state"] in ("suspected", "confirmed"):
                t1 = b["t"] if b else t_end
                cv2.rectangle(img, (tz(a["t"], z_max)[0], PAD), (tz(t1, 0)[0], PAD + H), BANDS[a["state"]], -1)
            else:
                cv2.line(img, (tz(a["t"], 0)[0], PAD), (tz(a["t"], 0)[0], PAD + H), (60, 170, 60), 2)
    # frames and axes
    cv2.rectangle(img, top(lo[0], hi[1]), top(hi[0], lo[1]), (0, 0, 0), 1)
    cv2.rectangle(img, (x0, PAD), (x0 + W_T, PAD + H), (0, 0, 0), 1)
    for z in np.arange(0.5, z_max, 0.5):
        p = tz(0, z)
        cv2.line(img, p, (x0 + W_T, p[1]), (225, 225, 225), 1)
        cv2.putText(img, f"{z:.1f}", (x0 - 26, p[1] + 4), FONT, 0.35, (90, 90, 90), 1, cv2.LINE_AA)
    step = 10 if t_end <= 120 else 60 if t_end <= 600 else 300
    for t in np.arange(0, t_end + 1e-6, step):
        p = tz(t, 0)
        cv2.putText(img, f"{t:.0f}", (p[0] - 8, PAD + H + 14), FONT, 0.35, (90, 90, 90), 1, cv2.LINE_AA)
    for e in doc["events"]:
        if e["kind"] == "reached_floor":
            p = tz(e["t"], 0)
            cv2.line(img, (p[0], PAD), (p[0], PAD + H), (0, 0, 0), 1)
    # paths: truth, baseline, ours
    paths: dict[tuple[str, object], list[tuple[float, float, float, float]]] = {}
    for s in doc["trace"]:
        for pid, x, y, z, *_ in s["truth"]:
            paths.setdefault(("truth", pid), []).append((s["t"], x, y, z))
        for tid, x, y, z in s["tri"]:
            paths.setdefault(("tri", tid), []).append((s["t"], x, y, z))
        for tid, x, y, z in s["ours"]:
            paths.setdefault(("ours", tid), []).append((s["t"], x, y, z))
    gap = 1.5
    for (who, key), pts in sorted(paths.items(), key=lambda kv: ("truth", "tri", "ours").index(kv[0][0])):
        colour = (150, 150, 150) if who == "truth" else _colour(key)
        width = 3 if who == "truth" else 1
        for a, b in pairwise(pts):
            if b[0] - a[0] > gap:
                continue
            if who == "tri":
                cv2.circle(img, top(b[1], b[2]), 1, (0, 0, 0), -1)
                cv2.circle(img, tz(b[0], b[3]), 1, (0, 0, 0), -1)
                continue
            cv2.line(img, top(a[1], a[2]), top(b[1], b[2]), colour, width, cv2.LINE_AA)
            cv2.line(img, tz(a[0], a[3]), tz(b[0], b[3]), colour, width, cv2.LINE_AA)
    title = (f"{doc['scenario']}  ({doc['mode']}, {doc['seconds']:g} s, dwell {doc['dwell_s']:g} s)   "
             "grey: truth  colour: ours  dots: triangulation")
    cv2.putText(img, title, (PAD, 18), FONT, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "top view (m)", (PAD, PAD + H + 22), FONT, 0.38, (60, 60, 60), 1, cv2.LINE_AA)
    cv2.putText(img, "height (m) over time (s); bands: alarm suspected / confirmed", (x0, PAD + H + 26), FONT, 0.38, (60, 60, 60), 1, cv2.LINE_AA)
    return img


def render(name: str, out_dir: Path = OUT, traces: Path = TRACES) -> Path:
    doc = json.loads((traces / f"{name}.json").read_text())
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.png"
    cv2.imwrite(str(path), draw(doc), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return path


def render_all(quick: bool = False, names: list[str] | None = None) -> list[Path]:
    available = sorted(p.stem for p in TRACES.glob("*.json")) if TRACES.exists() else []
    chosen = names or ([n for n in QUICK if n in available] if quick else available)
    return [render(n) for n in chosen]


if __name__ == "__main__":
    for p in render_all(names=sys.argv[1:] or None):
        print(p.relative_to(ROOT))
