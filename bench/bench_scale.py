"""Scale: how many rooms of 4 cameras at 320x240, 15 fps one box sustains in real time.

    .venv/bin/python bench/bench_scale.py [--rooms 1 2 3] [--seconds 20]

A real deployment on this machine, as processes: one Zenoh router, one alarm and one notify
service for the site, and per room one tracker and four captures.  The cameras are video files
(Motion-JPEG, rendered beforehand from the simulator's ``cross-2``: two people walking and
crossing, so every camera has motion all the time), read by the captures' ``file://`` source
in real time (paced at 15 fps) and looped; every room plays the same videos.  Decoding them
costs each capture about what an IP camera's MJPEG stream would.

For each number of rooms the bench waits until every camera publishes masks, lets the system
settle, then listens on the bus (a client of the router, like a dashboard) for ``seconds``:

- masks per second of every camera and their lag (arrival on the bus minus capture time);
- tracks per second of every room's tracker and their lag (arrival minus the step's time);
- each process's CPU share and peak RSS, and the capture's dropped frames (``/status``).

A number of rooms is sustained in real time when every camera publishes >= 95 % of its frame
rate, every tracker steps at >= 95 % of it, and the 95th percentile of both lags is <= 0.25 s
(under 4 frames).  The sweep stops at the first number of rooms that is not sustained.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "tests"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

from services.common.messages import _HEAD
from services.sim.export import render_scenario

SCENARIO = "cross-2"
FPS = 15.0
RATE_OK = 0.95  # of the frame rate
LAG_OK_S = 0.25  # p95 of masks and tracks lag
SITE_ID = "scale"


def header_t(payload: bytes) -> float:
    """The capture/step time of a message from its JSON header alone (no blob is decoded)."""
    _, _, hlen = _HEAD.unpack_from(payload)
    return json.loads(payload[_HEAD.size:_HEAD.size + hlen])["t"] / 1e9


def render_cameras(out: Path, seconds: float = 20.0) -> dict:
    """The scenario's four cameras as MJPG videos + calibrations; returns the room part of a site file."""
    summary = render_scenario(SCENARIO, out, duration_s=seconds)
    room = yaml.safe_load(summary.site.read_text())["rooms"][0]
    for cam in room["cameras"]:
        cam["source"] = str(out / cam["source"])
        cam["calibration"]["file"] = str(out / cam["calibration"]["file"])
        cam.update({"realtime": True, "loop": True})
    return room


def site_file(path: Path, room: dict, rooms: int, router: str, ports: dict[str, int], data_dir: Path) -> None:
    doc = {
        "site": SITE_ID,
        "rooms": [dict(room, id=f"room{i}", name=f"Room {i}") for i in range(rooms)],
        "bus": {"mode": "client", "connect": [router]},
        "services": {name: {"host": "127.0.0.1", "port": ports[name]} for name in ("alarm", "notify")},
        "storage": {"data_dir": str(data_dir)},
        "contacts": [{"id": "family", "name": "Family", "channels": ["console"]}],
        "notify": {"resident": "Anna", "dry_run": True},
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=False))


def _status(port: int) -> dict:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=5) as r:
        return json.loads(r.read())


def measure(rooms: int, seconds: float = 20.0, room_doc: dict | None = None, settle_s: float = 6.0) -> dict:
    """One deployment of ``rooms`` rooms; see the module docstring for what is measured."""
    import zenoh
    from helpers.procs import eldercare, free_port, stop, wait_port

    from bench.run import _proc_stats

    procs: dict[str, subprocess.Popen] = {}
    ports: dict[str, int] = {}
    arrivals: dict[str, list[tuple[float, float]]] = {}  # key -> [(arrival, message time)]
    listening = threading.Event()
    lock = threading.Lock()
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        room = room_doc or render_cameras(tmp / "cameras")
        cams = [c["id"] for c in room["cameras"]]
        logs = tmp / "logs"
        logs.mkdir()
        for name in ("router", "alarm", "notify", *(f"tracker-room{i}" for i in range(rooms)),
                     *(f"capture-room{i}-{c}" for i in range(rooms) for c in cams)):
            ports[name] = free_port()
        router = f"tcp/127.0.0.1:{ports['router']}"
        site = tmp / "site.yaml"
        site_file(site, room, rooms, router, ports, tmp / "data")

        log_files = []

        def start(name: str, *args: str) -> None:
            log_files.append(open(logs / f"{name}.log", "w"))  # noqa: SIM115 - closed after the processes stop
            procs[name] = eldercare(*args, stdout=log_files[-1])

        def on_sample(sample) -> None:
            if not listening.is_set():
                return
            now = time.time()
            payload = sample.payload.to_bytes()
            key = str(sample.key_expr)
            if key.endswith(("/masks", "/tracks")):
                with lock:
                    arrivals.setdefault(key, []).append((now, header_t(payload)))

        session = None
        try:
            start("router", "router", "--listen", router)
            wait_port(ports["router"])
            start("alarm", "alarm", "--site", str(site), "--port", str(ports["alarm"]))
            start("notify", "notify", "--site", str(site), "--port", str(ports["notify"]))
            for i in range(rooms):
                start(f"tracker-room{i}", "tracker", "--site", str(site), "--room", f"room{i}", "--port", str(ports[f"tracker-room{i}"]))
            for i in range(rooms):
                for c in cams:
                    n = f"capture-room{i}-{c}"
                    start(n, "capture", "--site", str(site), "--room", f"room{i}", "--camera", c, "--port", str(ports[n]))
            for n in procs:
                if n != "router":
                    wait_port(ports[n], 60.0)
            conf = zenoh.Config()
            conf.insert_json5("mode", json.dumps("client"))
            conf.insert_json5("connect/endpoints", json.dumps([router]))
            session = zenoh.open(conf)
            sub = session.declare_subscriber(f"eldercare/{SITE_ID}/**", on_sample)
            # every camera publishing, then settle (background learning, first races)
            want = {f"eldercare/{SITE_ID}/room{i}/cam/{c}/masks" for i in range(rooms) for c in cams}
            listening.set()
            deadline = time.time() + 60.0
            while time.time() < deadline:
                with lock:
                    if want <= set(arrivals):
                        break
                time.sleep(0.1)
            time.sleep(settle_s)
            with lock:
                arrivals.clear()
            cpu0 = {n: _proc_stats(p.pid)["cpu_s"] for n, p in procs.items()}
            t0 = time.time()
            time.sleep(seconds)
            with lock:
                window = {k: list(v) for k, v in arrivals.items()}
            wall = time.time() - t0
            stats = {n: _proc_stats(p.pid) for n, p in procs.items() if p.poll() is None}
            dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
            captures = {}
            for n in procs:
                if n.startswith("capture-") and n not in dead:
                    st = _status(ports[n])
                    captures[n] = {"frames_dropped": st["camera"]["frames_dropped"], "ms_per_frame": st["masks"]["ms_per_frame"]}
            trackers = {n: _status(ports[n]).get("step_ms") for n in procs if n.startswith("tracker-") and n not in dead}
            sub.undeclare()
        finally:
            if session is not None:
                session.close()
            for p in procs.values():
                stop(p)
            for f in log_files:
                f.close()
        tails = {n: (logs / f"{n}.log").read_text()[-600:] for n in dead}
    if dead:
        raise RuntimeError(f"{rooms} rooms: processes exited during the run: {dead}; log tails: {tails}")
    return summarise(rooms, cams, window, wall, stats, cpu0, captures, trackers)


def _lag(samples: list[tuple[float, float]]) -> np.ndarray:
    return np.array([a - t for a, t in samples]) if samples else np.array([np.inf])


def summarise(rooms: int, cams: list[str], window: dict, wall: float, stats: dict, cpu0: dict, captures: dict, trackers: dict) -> dict:
    cam_keys = [f"eldercare/{SITE_ID}/room{i}/cam/{c}/masks" for i in range(rooms) for c in cams]
    track_keys = [f"eldercare/{SITE_ID}/room{i}/tracks" for i in range(rooms)]
    cam_rates = [len(window.get(k, [])) / wall for k in cam_keys]
    track_rates = [len(window.get(k, [])) / wall for k in track_keys]
    masks_lag = np.concatenate([_lag(window.get(k, [])) for k in cam_keys])
    tracks_lag = np.concatenate([_lag(window.get(k, [])) for k in track_keys])
    cpu = {n: (st["cpu_s"] - cpu0.get(n, 0.0)) / wall for n, st in stats.items()}
    by_kind: dict[str, list[float]] = {}
    rss: dict[str, list[float]] = {}
    for n, share in cpu.items():
        kind = n.split("-")[0]
        by_kind.setdefault(kind, []).append(share)
        rss.setdefault(kind, []).append(stats[n]["vmhwm_mb"])
    p95 = lambda a: float(np.percentile(a, 95))
    ok = (min(cam_rates) >= RATE_OK * FPS and min(track_rates) >= RATE_OK * FPS
          and p95(masks_lag) <= LAG_OK_S and p95(tracks_lag) <= LAG_OK_S)
    return {
        "rooms": rooms, "cameras": rooms * len(cams), "seconds": round(wall, 1),
        "masks_fps_min": round(min(cam_rates), 2), "masks_fps_mean": round(float(np.mean(cam_rates)), 2),
        "tracks_hz_min": round(min(track_rates), 2), "tracks_hz_mean": round(float(np.mean(track_rates)), 2),
        "masks_lag_ms_median": round(1000 * float(np.median(masks_lag)), 1), "masks_lag_ms_p95": round(1000 * p95(masks_lag), 1),
        "tracks_lag_ms_median": round(1000 * float(np.median(tracks_lag)), 1), "tracks_lag_ms_p95": round(1000 * p95(tracks_lag), 1),
        "frames_dropped": int(sum(c["frames_dropped"] for c in captures.values())),
        "capture_ms_per_frame": round(float(np.mean([c["ms_per_frame"] for c in captures.values()])), 2) if captures else None,
        "tracker_step_ms": round(float(np.mean([v for v in trackers.values() if v is not None])), 2) if trackers else None,
        "cpu_cores_total": round(sum(cpu.values()), 2),
        "cpu_cores_by_kind": {k: round(sum(v), 2) for k, v in sorted(by_kind.items())},
        "rss_mb_max_by_kind": {k: round(max(v), 1) for k, v in sorted(rss.items())},
        "cpu_count": os.cpu_count(),
        "realtime": bool(ok),
    }


def sweep(max_rooms: int = 4, seconds: float = 20.0, rooms: list[int] | None = None) -> dict:
    """1, 2, ... rooms until one is not sustained (or ``rooms`` as given, all of them)."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        room = render_cameras(Path(tmp) / "cameras")
        for n in rooms or range(1, max_rooms + 1):
            row = measure(n, seconds, room_doc=room)
            rows.append(row)
            print(f"   scale: {n} room(s): masks {row['masks_fps_min']} fps min, tracks {row['tracks_hz_min']} Hz min, "
                  f"lag p95 {row['masks_lag_ms_p95']}/{row['tracks_lag_ms_p95']} ms, CPU {row['cpu_cores_total']} cores: "
                  f"{'real time' if row['realtime'] else 'NOT real time'}", flush=True)
            if not row["realtime"] and not rooms:
                break
    sustained = [r["rooms"] for r in rows if r["realtime"]]
    return {"scenario": SCENARIO, "fps": FPS, "rate_ok": RATE_OK, "lag_ok_s": LAG_OK_S, "rows": rows,
            "rooms_sustained": max(sustained) if sustained else 0}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rooms", type=int, nargs="*", help="these numbers of rooms (default: 1, 2, ... until one fails)")
    ap.add_argument("--max-rooms", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=20.0)
    a = ap.parse_args()
    print(json.dumps(sweep(a.max_rooms, a.seconds, a.rooms), indent=1))
