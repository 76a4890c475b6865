"""`make bench`: every benchmark, its baselines beside it, then docs/BENCHMARKS.md.

    .venv/bin/python bench/run.py --quick                 # a few minutes (make bench)
    .venv/bin/python bench/run.py --full                  # everything at full length (make bench-full)
    .venv/bin/python bench/run.py --quick --only accuracy --scenarios walk fall-forward
    .venv/bin/python bench/run.py --report-only           # re-render the doc from bench/results

Each section writes ``bench/results/<section>.json`` (mode, command, machine, date, wall time,
results, or the error that stopped it) and the report (bench/report.py) renders every file into
docs/BENCHMARKS.md; per-scenario pictures go to docs/bench/ (bench/plots.py).

Quick mode: short cuts of the scenarios (enough to cover each fall, its reduced dwell of
10 s and the lying of the ordinary scenes), fewer iterations and frames.  What it skips (the
long scenarios day-in-the-flat and sit-sofa-5min) keeps the rows of the last full run found in
bench/results, marked with their mode and date. Every row records the commit it ran on; a row whose
code has changed since (kept, or not rerun after a change) is marked stale in the doc and named in
a warning at the end of the run (bench/code_version.py). The sections of ON_REQUEST (the setups
beyond the library and the restarts under them: about 12 and 10 minutes) run in full mode or when named with --only.  A section that fails is recorded with its
error and the run goes on; the exit status is 1 when any section failed.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import platform
import shlex
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

import cv2
import numpy as np

from bench import code_version
from bench.accuracy import QUICK_SECONDS, accuracy, now

RESULTS = ROOT / "bench" / "results"
DOC = ROOT / "docs" / "BENCHMARKS.md"
PICTURES = ROOT / "docs" / "bench"

# ------------------------------------------------------------------ machine
def machine() -> dict:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        mem_gb = round(int(Path("/proc/meminfo").read_text().split()[1]) / 2**20, 1)
    except (OSError, ValueError, IndexError):
        mem_gb = None
    try:
        from importlib.metadata import version

        zenoh_v = version("eclipse-zenoh")
    except Exception:  # noqa: BLE001 - only a version string
        zenoh_v = None
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gb": mem_gb, "python": platform.python_version(),
            "numpy": np.__version__, "opencv": cv2.__version__, "zenoh": zenoh_v, "os": platform.platform(),
            "load_avg": [round(x, 2) for x in os.getloadavg()]}


# ------------------------------------------------------------------ sections
def tracker_speed(mode: str) -> dict:
    from bench.bench_tracker import speed

    iterations = 500 if mode == "quick" else 2000
    rows = [speed(p, c, iterations) for c in (2, 4, 8) for p in (1, 2, 3, 4, 5)]
    return {"iterations": iterations, "rows": rows}


def paper_loop_speed(mode: str) -> dict:
    from bench.baselines.paper_loop import compare_speed

    loop_it, ours_it = (10, 500) if mode == "quick" else (40, 2000)
    people = (1, 3, 5) if mode == "quick" else (1, 2, 3, 4, 5)
    rows = [compare_speed(p, 4, loop_it, ours_it) for p in people]
    return {"iterations_loop": loop_it, "iterations_ours": ours_it, "cameras": 4, "rows": rows}


def capture(mode: str) -> dict:
    from bench.bench_capture import measure

    before = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    try:
        return measure(150 if mode == "quick" else 300, 3.0 if mode == "quick" else 10.0)
    finally:
        if before:
            os.sched_setaffinity(0, before)


def simulator(mode: str) -> dict:
    from bench.bench_sim import measure

    n = 100 if mode == "quick" else 300
    rows = [measure("cross-2", n_frames=n), measure("walk", n_frames=n), measure("cross-3", n_frames=n, start=8.0)]
    if mode == "full":
        rows.append(measure("cross-2", n_frames=n, truth=True))
    return {"rows": rows}


def setups(mode: str) -> dict:
    from bench.bench_setups import sweep

    return sweep(setups=True, people=True)


def restarts(mode: str) -> dict:
    from bench.bench_setups import restarts as sweep

    return sweep()


def crossing(mode: str) -> dict:
    from bench.bench_crossing import sweep

    return sweep("walk", QUICK_SECONDS["walk"] if mode == "quick" else None)


def alarm(mode: str) -> dict:
    from bench.bench_alarm import measure

    seconds = 40.0 if mode == "quick" else 120.0
    return {"rows": [measure(4, seconds), measure(1, seconds)]}


def notify(mode: str) -> dict:
    from bench.bench_notify import measure

    return measure(10 if mode == "quick" else 30)


# ------------------------------------------------------------------ the whole system as processes
def _proc_stats(pid: int) -> dict:
    status = Path(f"/proc/{pid}/status").read_text()
    kb = {line.split(":")[0]: int(line.split()[1]) for line in status.splitlines() if line.startswith(("VmHWM", "VmRSS"))}
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    cpu_s = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return {"vmhwm_mb": round(kb.get("VmHWM", 0) / 1024, 1), "vmrss_mb": round(kb.get("VmRSS", 0) / 1024, 1), "cpu_s": round(cpu_s, 2)}


def system(mode: str) -> dict:
    """The demo's site (services/demo/site.py: one room, 4 simulated cameras playing fall-forward in
    real time) as real processes through a real Zenoh router, notify sending to the fake Twilio of
    the tests: peak RSS and CPU per process, bus bytes per key, fall -> first Twilio request."""
    import subprocess
    import tempfile

    import yaml
    import zenoh
    from helpers.fake_twilio import FakeTwilio
    from helpers.procs import eldercare, stop, wait_port

    from services.demo.site import ROOM_ID, prepare

    dwell = 10.0 if mode == "quick" else 60.0
    seconds = 6.9 + dwell + 6.0
    procs: dict[str, subprocess.Popen] = {}
    counts: dict[str, list[int]] = {}
    first_masks: list[float] = []
    with tempfile.TemporaryDirectory() as tmp, FakeTwilio() as fake:
        ds = prepare(Path(tmp) / "run", "fall-forward", dwell_s=dwell, port_base=20000 + os.getpid() % 20000)
        doc = yaml.safe_load(ds.site_path.read_text())
        doc["contacts"] = [{"id": "daughter", "name": "Ana", "phone": "+15005550001", "channels": ["sms", "call"]}]
        doc["notify"] = {"resident": "Anna", "twilio_from": "+15005550006", "twilio_base_url": fake.url,
                         "public_base_url": f"http://127.0.0.1:{ds.ports.notify}", "dry_run": False}
        ds.site_path.write_text(yaml.safe_dump(doc, sort_keys=False))
        env = {"ELDERCARE_TWILIO_ACCOUNT_SID": fake.account_sid, "ELDERCARE_TWILIO_AUTH_TOKEN": fake.auth_token,
               "ELDERCARE_SECRETS_DIR": str(ds.run_dir / "secrets")}
        logs = ds.run_dir / "logs"
        site, p = str(ds.site_path), ds.ports

        def start(name: str, *args: str) -> None:
            procs[name] = eldercare(*args, env=env, stdout=open(logs / f"{name}.log", "w"))

        session = None
        try:
            start("router", "router", "--listen", p.router_endpoint)
            wait_port(p.router)
            conf = zenoh.Config()
            conf.insert_json5("mode", json.dumps("client"))
            conf.insert_json5("connect/endpoints", json.dumps([p.router_endpoint]))
            session = zenoh.open(conf)

            def on_sample(sample) -> None:
                key = str(sample.key_expr)
                n = len(sample.payload.to_bytes())
                c = counts.setdefault(key, [0, 0])
                c[0] += 1
                c[1] += n
                if key.endswith("/masks") and not first_masks:
                    first_masks.append(time.time())

            sub = session.declare_subscriber("**", on_sample)
            start("alarm", "alarm", "--site", site, "--port", str(p.alarm))
            start("notify", "notify", "--site", site, "--port", str(p.notify))
            start("tracker", "tracker", "--site", site, "--room", ROOM_ID, "--port", str(p.tracker))
            for port in (p.alarm, p.notify, p.tracker):
                wait_port(port, 30.0)
            cpu0 = {n: _proc_stats(pr.pid)["cpu_s"] for n, pr in procs.items()}
            for c in ds.cameras:
                start(f"capture-{c}", "capture", "--site", site, "--room", ROOM_ID, "--camera", c, "--port", str(p.capture[c]))
            deadline = time.time() + 30
            while not first_masks and time.time() < deadline:
                time.sleep(0.01)
            if not first_masks:
                raise RuntimeError(f"no masks on the bus 30 s after starting the captures (logs: {logs})")
            t_start = first_masks[0]
            time.sleep(max(0.0, t_start + seconds - time.time()))
            wall = time.time() - t_start
            stats = {n: _proc_stats(pr.pid) for n, pr in procs.items() if pr.poll() is None}
            dead = {n: pr.returncode for n, pr in procs.items() if pr.poll() is not None}
            sub.undeclare()
        finally:
            if session is not None:
                session.close()
            for pr in procs.values():
                stop(pr)
        posts = sorted(r.t for r in fake.posts())
        tails = {n: (logs / f"{n}.log").read_text()[-600:] for n in dead}
    if dead:
        raise RuntimeError(f"processes exited during the run: {dead}; log tails: {tails}")
    targets = {"capture": 150.0, "tracker": 250.0, "alarm": 150.0, "notify": 150.0}
    rss = []
    for n, st in stats.items():
        kind = n.split("-")[0]
        cpu = st["cpu_s"] - cpu0.get(n, 0.0)
        rss.append({"name": n, **st, "cpu_share": round(cpu / wall, 3), "target_mb": targets.get(kind),
                    "ok": None if kind not in targets else st["vmhwm_mb"] <= targets[kind]})
    room_cpu = sum(r["cpu_share"] for r in rss if r["name"] != "router")
    by_kind: dict[str, list[int]] = {}
    for key, (n, b) in counts.items():
        k = key.split("/")
        kind = "masks" if key.endswith("/masks") else k[3] if len(k) > 3 else key
        agg = by_kind.setdefault(kind, [0, 0])
        agg[0] += n
        agg[1] += b
    bandwidth = {k: {"messages": n, "bytes": b, "bytes_per_s": round(b / wall)} for k, (n, b) in sorted(by_kind.items())}
    floor_t = next((e.t for e in ds.events if e.kind == "reached_floor"), None)
    latency = None
    if posts and floor_t is not None:
        first = posts[0] - (t_start + floor_t)
        latency = {"fall_to_first_request_s": round(first, 3), "minus_dwell_s": round(first - dwell, 3), "requests": len(posts)}
    return {"scenario": "fall-forward", "cameras": len(ds.cameras), "dwell_s": dwell, "seconds": round(wall, 1), "processes": rss,
            "room_cpu_cores": round(room_cpu, 3), "rooms_per_2_cores_estimate": round(2 / room_cpu, 1) if room_cpu else None,
            "bandwidth": bandwidth, "bus_bytes_per_s": round(sum(b for _, b in counts.values()) / wall),
            "latency": latency, "twilio_requests": len(posts)}


def scale(mode: str) -> dict:
    from bench.bench_scale import sweep

    return sweep(max_rooms=4 if mode == "quick" else 6, seconds=10.0 if mode == "quick" else 30.0)


# ------------------------------------------------------------------ runner
SECTIONS: dict[str, Callable[..., dict]] = {
    "accuracy": accuracy,
    "tracker_speed": tracker_speed,
    "paper_loop": paper_loop_speed,
    "capture": capture,
    "simulator": simulator,
    "crossing": crossing,
    "setups": setups,
    "restarts": restarts,
    "alarm": alarm,
    "notify": notify,
    "system": system,
    "scale": scale,
}


# sections a quick run without --only leaves out (their last results stay, with their mode and date): long ones
ON_REQUEST = ("setups", "restarts")


def load(section: str) -> dict | None:
    path = RESULTS / f"{section}.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _plain(o: Any) -> Any:
    """numpy scalars and arrays as JSON (a section's numbers must not be lost to a numpy bool)."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON")


def run_section(section: str, mode: str, command: str, **kw: Any) -> dict:
    print(f"== {section} ({mode})", flush=True)
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"section": section, "mode": mode, "command": command, "date": now(), "machine": machine(),
                           "code": code_version.stamp(paths=code_version.SECTION_PATHS.get(section, code_version.CODE_PATHS))}
    try:
        if section == "accuracy":
            kw["previous"] = (load("accuracy") or {}).get("results")
        rec["results"] = SECTIONS[section](mode, **kw)
        rec["ok"] = not rec["results"].get("errors")
    except Exception as e:  # noqa: BLE001 - a failed section says so in the doc
        rec["ok"] = False
        rec["error"] = f"{type(e).__name__}: {e}"
        rec["traceback"] = traceback.format_exc(limit=6)
        print(rec["traceback"], file=sys.stderr, flush=True)
    rec["wall_s"] = round(time.perf_counter() - t0, 1)
    RESULTS.mkdir(parents=True, exist_ok=True)
    try:
        text = json.dumps(rec, indent=1, default=_plain)
    except (TypeError, ValueError) as e:  # the section's error is recorded, not the run's end
        rec = {k: v for k, v in rec.items() if k != "results"}
        rec.update(ok=False, error=f"its results cannot be written as JSON: {e}")
        text = json.dumps(rec, indent=1, default=str)
    (RESULTS / f"{section}.json").write_text(text + "\n")
    print(f"   {section}: {'ok' if rec['ok'] else 'FAILED'} in {rec['wall_s']} s", flush=True)
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    m = ap.add_mutually_exclusive_group()
    m.add_argument("--quick", action="store_true", help="a few minutes (default)")
    m.add_argument("--full", action="store_true", help="full-length scenarios, more iterations")
    ap.add_argument("--only", nargs="*", choices=list(SECTIONS), help="run only these sections (the others keep their results)")
    ap.add_argument("--scenarios", nargs="*", help="accuracy: only these scenarios (the other rows are kept)")
    ap.add_argument("--seeds", nargs="*", type=int, help="accuracy: seeds (default 0)")
    ap.add_argument("--report-only", action="store_true", help="re-render docs/BENCHMARKS.md and the pictures, run nothing")
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args(argv)
    mode = "full" if args.full else "quick"
    argv_s = " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    failed = []
    t0 = time.perf_counter()
    if not args.report_only:
        for section in args.only or [s for s in SECTIONS if mode == "full" or s not in ON_REQUEST]:
            base = f".venv/bin/python bench/run.py --{mode} --only {section}"
            kw: dict[str, Any] = {}
            if section == "accuracy":
                if args.scenarios:
                    kw["scenarios"] = args.scenarios
                    base += " --scenarios " + " ".join(args.scenarios)
                if args.seeds:
                    kw["seeds"] = args.seeds
                    base += " --seeds " + " ".join(map(str, args.seeds))
            rec = run_section(section, mode, base, **kw)
            if not rec["ok"]:
                failed.append(section)
    from bench import report

    if not args.no_plots:
        from bench import plots

        try:
            plots.render_all(quick=mode == "quick")
        except Exception:  # noqa: BLE001 - the doc says when pictures are missing
            traceback.print_exc()
            failed.append("plots")
    last = RESULTS / "last_run.json"
    if args.report_only and last.exists():
        run = json.loads(last.read_text())  # the doc names the run that produced the results, not this re-render
    else:
        run = {"command": f".venv/bin/python bench/run.py {argv_s}".strip(), "wall_s": round(time.perf_counter() - t0, 1),
               "date": now(), "failed": failed}
        RESULTS.mkdir(parents=True, exist_ok=True)
        last.write_text(json.dumps(run) + "\n")
    report.write(DOC, run=run)
    rows = ((load("accuracy") or {}).get("results") or {}).get("rows", [])
    history = code_version.changes()
    note = report.stale_note(rows, [code_version.changed_since(r, history) for r in rows], list_rows=False)
    if note:  # kept rows of long scenarios, rows not rerun after a change, or not known: the doc says so, and so does this
        print(f"WARNING (accuracy rows, marked ² in {DOC.relative_to(ROOT)}): {note.replace('**', '')}", file=sys.stderr)
    print(f"wrote {DOC.relative_to(ROOT)} in {time.perf_counter() - t0:.0f} s" + (f"; FAILED: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
