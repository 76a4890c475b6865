"""docs/BENCHMARKS.md from bench/results/*.json (written by bench/run.py).

    .venv/bin/python bench/report.py            # re-render the doc from the stored results

Every table says which command produced it, in which mode, when and on what machine; a
section whose benchmark failed shows the error instead of numbers, and one never run says so.
The explanatory prose lives here, next to the tables it explains.
"""
from __future__ import annotations

import json
import math
import statistics
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

try:
    from bench import code_version
except ImportError:  # run as a script: bench/report.py
    import code_version  # type: ignore[no-redef]

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
PICTURES = ROOT / "docs" / "bench"

# (section key, title) in the order of the doc
SECTIONS = [
    ("accuracy", "Tracking accuracy over the scenario library"),
    ("falls", "Fall detection"),
    ("capture_option", "A capture option beside the defaults: outline ghosts"),
    ("crossing", "Two cameras along one line: why the calibration report warns"),
    ("setups", "The guarantee under camera setups and people the library does not have"),
    ("restarts", "Restarts with someone in the room, under those setups and people"),
    ("tracker_speed", "Tracker speed"),
    ("paper_loop", "Speed-up over the 2009 method as a Python loop"),
    ("capture", "Capture"),
    ("simulator", "Simulator"),
    ("alarm", "Alarm"),
    ("notify", "Notify"),
    ("system", "Whole system: memory, bus bandwidth, end-to-end latency"),
    ("scale", "Rooms per box: a scale test over a real Zenoh router"),
    ("bus_security", "Bus security: authentication, access control and TLS"),
    ("pictures", "Pictures"),
]


# ------------------------------------------------------------------ helpers
def load_results(directory: Path = RESULTS) -> dict[str, dict]:
    out = {}
    for p in sorted(Path(directory).glob("*.json")):
        try:
            out[p.stem] = json.loads(p.read_text())
        except ValueError as e:
            out[p.stem] = {"section": p.stem, "ok": False, "error": f"unreadable {p.name}: {e}"}
    return out


def cm(m: float | None) -> str:
    return "–" if m is None or math.isnan(m) else f"{m * 100:.1f} cm"


def pct(x: float | None) -> str:
    return "–" if x is None else f"{x * 100:.0f} %"


def table(header: list[str], rows: Iterable[Iterable[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def machine_line(rec: dict) -> str:
    m = rec.get("machine") or {}
    load = m.get("load_avg")
    return (f"mode **{rec.get('mode', '?')}**, {rec.get('date', '?')}, {m.get('cpu', '?')} × {m.get('cores', '?')} cores"
            + (f", load average {load[0]}" if load else "") + f", took {rec.get('wall_s', '?')} s")


def provenance(rec: dict) -> str:
    code = rec.get("code") or {}
    on = (f", on commit {code['commit'][:7]}" + (" with uncommitted changes to the code" if code.get("modified") else "")) if code.get("commit") else ""
    return f"    {rec.get('command', '?')}\n\n{machine_line(rec)}{on}."


def failure(rec: dict | None, command: str) -> str | None:
    """The text of a section that has no numbers to show, or None."""
    if rec is None:
        return f"**Not run yet.** Run `{command}`."
    if rec.get("error"):
        tb = rec.get("traceback", "").rstrip()
        return (f"**FAILED** ({machine_line(rec)}): `{rec['error']}`\n\n    {rec.get('command', command)}"
                + ("\n\n```\n" + tb + "\n```" if tb else ""))
    return None


# ------------------------------------------------------------------ fall scoring (pure, on result rows)
def fall_rows(rows: list[dict]) -> list[dict]:
    """Per scenario: expected, when the faller reached the floor, what ours and each aspect-ratio
    camera confirmed, and which of those are false alarms."""
    out = []
    for r in rows:
        positive = bool(r.get("expect", {}).get("fall_alarm"))
        floors = [e["t"] for e in r.get("events", []) if e["kind"] == "reached_floor"]
        floor = min(floors) if floors else None
        res = {"scenario": r["scenario"], "seed": r.get("seed", 0), "positive": positive, "floor": floor,
               "seconds": r["seconds"], "dwell_s": r["dwell_s"], "mode": r.get("mode"), "kept": r.get("kept_from_earlier_run", False),
               "expect_cancelled": bool(r.get("expect", {}).get("alarm_cancelled"))}
        res["ours"] = _judge(r["ours"]["alarms"], positive, floor)
        res["ours"]["cancelled"] = any(a["kind"] == "fall" and a["state"] == "cancelled" for a in r["ours"]["alarms"])
        res["ours"]["other_confirmed"] = sorted({a["kind"] for a in r["ours"]["alarms"] if a["kind"] != "fall" and a["state"] == "confirmed"})
        res["aspect_ratio"] = {c: _judge(ch, positive, floor) for c, ch in sorted(r.get("aspect_ratio", {}).items())}
        out.append(res)
    return out


def _judge(changes: list[dict], positive: bool, floor: float | None) -> dict:
    confirmed = sorted(a["t"] for a in changes if a.get("kind") == "fall" and a.get("state") == "confirmed")
    if positive and floor is not None:
        hits = [t for t in confirmed if t >= floor - 0.5]
        detected = bool(hits)
        false = len(confirmed) - (1 if detected else 0)
        return {"detected": detected, "confirmed": confirmed, "delay_s": round(hits[0] - floor, 2) if hits else None, "false_alarms": false}
    return {"detected": False, "confirmed": confirmed, "delay_s": None, "false_alarms": len(confirmed)}


def fall_metrics(frows: list[dict]) -> dict:
    """Sensitivity, specificity, delays and false alarms per simulated hour for ours, each
    aspect-ratio camera alone, and the aspect-ratio cameras OR-ed together."""
    pos = [r for r in frows if r["positive"]]
    neg = [r for r in frows if not r["positive"]]
    neg_hours = sum(r["seconds"] for r in neg) / 3600

    def metrics(judge) -> dict:
        js_pos = [judge(r) for r in pos]
        js_neg = [judge(r) for r in neg]
        delays = [j["delay_s"] for j in js_pos if j["delay_s"] is not None]
        dwell = [r["dwell_s"] for r, j in zip(pos, js_pos) if j["delay_s"] is not None]
        false = sum(j["false_alarms"] for j in js_neg + js_pos)
        return {"sensitivity": sum(j["detected"] for j in js_pos) / len(pos) if pos else None,
                "specificity": sum(j["false_alarms"] == 0 for j in js_neg) / len(neg) if neg else None,
                "positives": len(pos), "negatives": len(neg),
                "median_delay_s": round(statistics.median(delays), 2) if delays else None,
                "max_delay_s": round(max(delays), 2) if delays else None,
                "median_delay_minus_dwell_s": round(statistics.median(d - w for d, w in zip(delays, dwell)), 2) if delays else None,
                "false_alarms": false, "false_alarms_ordinary": sum(j["false_alarms"] for j in js_neg),
                "false_per_hour_ordinary": round(sum(j["false_alarms"] for j in js_neg) / neg_hours, 2) if neg_hours else None}

    cams = sorted({c for r in frows for c in r["aspect_ratio"]})
    out = {"ours": metrics(lambda r: r["ours"]), "ordinary_hours": round(neg_hours, 3)}
    for c in cams:
        out[f"aspect_ratio {c}"] = metrics(lambda r, c=c: r["aspect_ratio"].get(c, _judge([], r["positive"], r["floor"])))

    def any_cam(r):
        js = list(r["aspect_ratio"].values())
        det = [j for j in js if j["detected"]]
        return {"detected": bool(det), "delay_s": min((j["delay_s"] for j in det), default=None),
                "false_alarms": max((j["false_alarms"] for j in js), default=0), "confirmed": []}

    if cams:
        out["aspect_ratio any camera"] = metrics(any_cam)
    return out


# ------------------------------------------------------------------ sections
def s_accuracy(rec: dict | None) -> str:
    cmd = ".venv/bin/python bench/run.py --quick --only accuracy"
    head = """Each scenario of `services/sim/scenarios/` rendered by the simulator (4 cameras in the upper
corners, 320x240, 15 fps), run through the real capture and tracker cores in lockstep (the
pipeline of `eldercare replay`, `bench/baselines/common.py`) and scored against each person's
torso centre (`services/replay/evaluate.py`: one-to-one matching within 0.75 m; the first 2 s,
while capture learns its background, are not scored; an identity switch must hold 0.5 s).

Baseline beside ours, on the very masks our tracker got: **blob triangulation**
(`bench/baselines/triangulate.py`): per camera the motion mask's connected components, their
centroids triangulated over every camera pair with `cv2.triangulatePoints`, ghosts removed by
the other cameras, nearest-neighbour tracking; its height is placed at the torso by the
tracker's own rule so the 3D errors compare like with like. Each cell is **ours / baseline**.
Quick mode scores the first seconds of each scene (column "scored"); full mode the whole
scene. A false track is a track matched to nobody; a *phantom* is one off every person's body
(a false track on someone's body is a second race on them, e.g. on the legs of a lying
person): "longest phantom" is the longest time a track spent off every body, "duplicate tracks" the
track-seconds of all false tracks on someone's body (a second track on one person). Targets: median
≤ 10 cm and p95 ≤ 20 cm for 1-3 people, no identity switch when people cross, no phantom over
2 s in an empty room, duplicate tracks 1 s at most in all. Rows named `SCENARIO@S` start the cameras S s into the scene, with someone
already in the room (capture's first background holds them); they run seeds 0-5, of which 3-5 were added as a check on
seeds their mechanisms had not been built on (what they showed is in docs/TRACKER.md's known limitations); the `*-still-drift` scenes keep
people still while the room's light drifts by 12-14 % (periods of 40-90 s; a bright, a dim and a
two-person room); `lie-sofa-high` has a 1.86 m man lie on a 0.52 m sofa, the top of his hull at
the lying probe's limit. Each row records the commit it ran on: ¹ marks a row not run by the command
above (kept from an earlier run), ² one whose code has changed since it ran (a commit since to the
packages a scene run loads or to `bench/accuracy.py`: `bench/code_version.py`)."""
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    res = rec["results"]
    rows = sorted(res["rows"], key=lambda r: (r["scenario"], r.get("seed", 0)))
    body = [head, provenance(rec)]
    history = code_version.changes(ROOT)
    since = [code_version.changed_since(r, history, ROOT) for r in rows]
    t = []
    for r, changed in zip(rows, since):
        o, b = r["ours"], r["triangulation"]
        name = r["scenario"] + (f" (seed {r['seed']})" if r.get("seed") else "")
        if r.get("kept_from_earlier_run"):
            name += " ¹"
        if changed or (r.get("code") or {}).get("modified"):
            name += " ²"
        t.append([name, f"{r['seconds']:g} / {r['scenario_seconds']:g} s", r["people"],
                  f"{cm(o['median_error_m'])} / {cm(b['median_error_m'])}", f"{cm(o['p95_error_m'])} / {cm(b['p95_error_m'])}",
                  f"{o['identity_switches']} / {b['identity_switches']}", f"{pct(o['tracked_fraction'])} / {pct(b['tracked_fraction'])}",
                  f"{o['longest_false_track_s']:g} / {b['longest_false_track_s']:g} s",
                  f"{_num(o.get('longest_phantom_s'))} / {_num(b.get('longest_phantom_s'))} s",
                  f"{_num(o.get('duplicate_track_s'))} / {_num(b.get('duplicate_track_s'))} s"])
    body.append(table(["scenario", "scored", "people", "median 3D error", "p95", "identity switches", "tracked", "longest false track",
                       "longest phantom", "duplicate tracks"], t))
    kept = [r for r in rows if r.get("kept_from_earlier_run")]
    if kept:
        body.append("¹ not run by this command: kept from an earlier run — " + "; ".join(
            f"{r['scenario']}: mode {r.get('mode')}, {r.get('date', '?')}" for r in kept) + ".")
    stale = stale_note(rows, since)
    if stale:
        body.append(stale)
    agg = _aggregate(rows)
    if agg:
        body.append("Over all scored frames of the rows above (median of the per-scenario medians, mean of the "
                    "p95s, sum of switches):\n\n" + table(["", "median 3D error", "mean p95", "identity switches", "mean tracked"], agg))
    for e in res.get("errors", []):
        body.append(f"**FAILED** scenario {e['scenario']} (seed {e['seed']}): `{e['error']}`\n\n```\n{e.get('traceback', '').rstrip()}\n```")
    return "\n\n".join(body)


def _num(x: float | None) -> str:
    return "–" if x is None else f"{x:g}"


def _row_name(r: dict) -> str:
    return r["scenario"] + (f" (seed {r['seed']})" if r.get("seed") else "")


def stale_line(rec: dict) -> str | None:
    """For a section judged like the accuracy rows (bench/code_version.py SECTION_PATHS): whether the code that
    decides its numbers changed since its run, or None when it did not."""
    paths = code_version.SECTION_PATHS[rec["section"]]
    changed = code_version.changed_since(rec, code_version.changes(ROOT), ROOT, paths)
    if changed is None:
        return "Whether the code changed since this run is not known here (git could not say)."
    if (rec.get("code") or {}).get("modified"):
        return "**Run on uncommitted changes to the code that decides it** (not the code of any commit)."
    if changed:
        newest = changed[0]
        return (f"**Stale: {len(changed)} commit(s) to the code that decides this table came after its run** (the newest "
                f"{newest.commit}, {newest.date.strftime('%Y-%m-%d %H:%M')}: {newest.subject[:80]}); rerun it.")
    return None


def stale_note(rows: list[dict], since: list[list | None], list_rows: bool = True) -> str | None:
    """The footnote on rows whose numbers are not those of the code as it is (bench/code_version.py), or None
    (``list_rows``: name each row, else only count them)."""
    paths = ", ".join(f"`{p}`" if p.endswith(".py") else f"`{p}/`" for p in code_version.CODE_PATHS)
    changed = [(r, c) for r, c in zip(rows, since) if c]
    modified = [r for r in rows if (r.get("code") or {}).get("modified")]
    unknown = [r for r, c in zip(rows, since) if c is None]
    notes = []
    if changed:
        newest = max((c for _, cs in changed for c in cs), key=lambda c: c.date)
        count = len({c.commit for _, cs in changed for c in cs})
        notes.append(f"**² stale: {len(changed)} row(s) ran on older code**: {count} commit(s) to the code a scene runs ({paths}) came after them (the newest {newest.commit}, "
                     f"{newest.date.strftime('%Y-%m-%d %H:%M')}: {newest.subject[:80]}); rerun them"
                     + (" — " + "; ".join(f"{_row_name(r)} ({r.get('date', '?')})" for r, _ in changed) if list_rows else "") + ".")
    if modified:
        notes.append(f"**² run on uncommitted changes to the code a scene runs** ({paths}; not the code of any commit): "
                     + "; ".join(_row_name(r) for r in modified) + ".")
    if unknown and len(unknown) == len(rows):
        notes.append("Whether the code changed since these rows were run is not known here (git could not say).")
    elif unknown:
        notes.append("Not known whether the code changed since: " + "; ".join(_row_name(r) for r in unknown) + ".")
    return "\n\n".join(notes) or None


def _aggregate(rows: list[dict]) -> list[list]:
    out = []
    for key, label in (("ours", "ours"), ("triangulation", "blob triangulation")):
        ss = [r[key] for r in rows if not math.isnan(r[key]["median_error_m"]) and r[key]["tracked_fraction"] is not None]
        if not ss:
            continue
        out.append([label, cm(statistics.median(s["median_error_m"] for s in ss)), cm(statistics.mean(s["p95_error_m"] for s in ss)),
                    sum(s["identity_switches"] for s in ss), pct(statistics.mean(s["tracked_fraction"] for s in ss))])
    return out


def s_falls(rec: dict | None) -> str:
    head = """From the same runs as the accuracy table: our alarm engine on our tracks, against the
**single-camera bounding-box aspect-ratio detector** of the classic literature
(`bench/baselines/aspect_ratio.py`: the largest blob of one camera's motion mask wider than tall
→ suspected, for the dwell → confirmed), run on each camera alone and, generously, on the 4
cameras OR-ed. Positives are the scenarios whose `expect.fall_alarm` is true; every other
scenario (fall-getup included: its alarm must be cancelled, not confirmed) is a negative.
Detected: a confirmed fall alarm at or after the moment the faller reached the floor (the
simulator's `reached_floor` event); every other confirmed fall alarm is a false alarm. Delay:
reached the floor → confirmed, which contains the dwell. Both detectors use the same dwell:
**10 s in quick mode** (`rules={"fall": {"dwell_s": 10}}`; 30 s for fall-getup, whose faller is
up after 20 s) and the default **60 s in full mode**."""
    cmd = ".venv/bin/python bench/run.py --quick --only accuracy"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    rows = rec["results"]["rows"]
    fr = fall_rows(rows)
    m = fall_metrics(fr)
    body = [head, provenance(rec)]
    mt = []
    for k, v in m.items():
        if not isinstance(v, dict):
            continue
        mt.append([k, f"{pct(v['sensitivity'])} ({v['positives']})", f"{pct(v['specificity'])} ({v['negatives']})",
                   "–" if v["median_delay_s"] is None else f"{v['median_delay_s']:g} s (max {v['max_delay_s']:g})",
                   "–" if v["median_delay_minus_dwell_s"] is None else f"{v['median_delay_minus_dwell_s']:g} s",
                   v["false_alarms"], "–" if v["false_per_hour_ordinary"] is None else f"{v['false_per_hour_ordinary']:g}"])
    body.append(table(["detector", "sensitivity (falls)", "specificity (ordinary)", "delay floor → confirmed, median",
                       "delay − dwell", "false alarms", f"false alarms / hour of ordinary scenes ({m['ordinary_hours'] * 60:.1f} min)"], mt))
    day = [r for r in fr if r["scenario"] == "day-in-the-flat"]
    if day:
        d = day[0]
        hours = d["seconds"] / 3600
        ar_any = max((j["false_alarms"] for j in d["aspect_ratio"].values()), default=0)
        ar_each = ", ".join(f"{c} {j['false_alarms']}" for c, j in d["aspect_ratio"].items())
        body.append(f"**False alarms per simulated hour of ordinary life** (`day-in-the-flat`, {d['seconds'] / 60:.0f} min, mode "
                    f"{d['mode']}, dwell {d['dwell_s']:g} s): ours **{d['ours']['false_alarms'] / hours:.2f}** "
                    f"({d['ours']['false_alarms']} confirmed fall alarms); aspect ratio per camera {ar_each} alarms "
                    f"(= up to {ar_any / hours:.2f} per hour for one camera).")
    else:
        body.append("**False alarms per simulated hour of ordinary life** (`day-in-the-flat`): **not measured yet** — it runs in "
                    "full mode only: `.venv/bin/python bench/run.py --full --only accuracy --scenarios day-in-the-flat`.")
    t = []
    for r in sorted(fr, key=lambda r: (not r["positive"], r["scenario"])):
        o = r["ours"]
        ours = ", ".join(f"{x:g} s" for x in o["confirmed"]) or "none"
        if o["cancelled"]:
            ours += " (a suspected alarm cancelled)"
        if o["other_confirmed"]:
            ours += f"; also confirmed: {', '.join(o['other_confirmed'])}"
        ar = ", ".join(f"{c} {', '.join(f'{x:g}' for x in j['confirmed'])} s" for c, j in r["aspect_ratio"].items() if j["confirmed"]) or "none"
        verdict_o = ("detected" if o["detected"] else "**missed**") if r["positive"] else ("ok" if not o["false_alarms"] else f"**{o['false_alarms']} false**")
        ar_det = sum(j["detected"] for j in r["aspect_ratio"].values())
        ar_false = sum(bool(j["false_alarms"]) for j in r["aspect_ratio"].values())
        verdict_a = f"{ar_det}/{len(r['aspect_ratio'])} cameras detected" if r["positive"] else f"{ar_false}/{len(r['aspect_ratio'])} cameras false"
        t.append([r["scenario"], "fall" if r["positive"] else "ordinary", f"{r['seconds']:g} s", f"{r['dwell_s']:g} s",
                  "–" if r["floor"] is None else f"{r['floor']:g} s", ours, verdict_o, ar, verdict_a])
    body.append("Per scenario (times from the start of the scene):\n\n" + table(
        ["scenario", "kind", "scored", "dwell", "reached floor", "ours: confirmed at", "ours", "aspect ratio: confirmed at", "aspect ratio"], t))
    return "\n\n".join(body)


def option_cell(s: dict) -> str:
    """median / p95 (cm) / identity switches / mean tracked / longest phantom of one scenario's summary."""
    return " / ".join([cm(s["median_error_m"]).replace(" cm", ""), cm(s["p95_error_m"]).replace(" cm", ""), str(s["identity_switches"]),
                       pct(s["tracked_fraction"]), f"{s.get('longest_phantom_s') or 0.0:.1f} s"])


def s_capture_option(rec: dict | None) -> str:
    head = """A capture setting beside the defaults, to measure a default before and after it changes: here
*outline ghosts* off (`ghost_edge_ratio` 0; on, 2.0, by default: a still blob whose outline is
an edge of the background and not of the frame is a ghost and heals even under a race that has
not walked; someone who stood still while a background was learnt is told from a ghost by their
outline and shows; docs/TRACKER.md). Each scenario's quick window (seed 0) through capture and
our tracker, with the defaults and with the setting; not part of `make bench` (it doubles the
accuracy run). Cells: median / p95 3D error (cm) / identity switches / mean tracked / longest
phantom."""
    cmd = ".venv/bin/python bench/bench_capture_option.py '{\"ghost_edge_ratio\": 0.0}'"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad

    option = json.dumps(rec["results"]["capture"], sort_keys=True)
    rows = [[r["scenario"], f"{r['seconds']:g} s", option_cell(r["defaults"]), option_cell(r["option"])] for r in rec["results"]["rows"]]
    return "\n\n".join([head, provenance(rec), table(["scenario", "window", "defaults", f"with `{option}`"], rows)])


def s_tracker_speed(rec: dict | None) -> str:
    head = """Iterations per second of the evolutive algorithm on one core (`OPENBLAS_NUM_THREADS=1`,
`cv2.setNumThreads(1)`), 320x240 masks of upright people (cylinders of 0.2 m radius projected
into every camera, cameras on a circle round a 5 x 4 m room), explorer race of 400 plus one race
of 50 per person (paper: 12 iterations/s on a Pentium IV). "step" is one step of the service
(one iteration plus the per-frame work: integral images of every mask, abduction rays, height
probe, colour learning, claims, merges); "per frame" is that extra work. Target ≥ 1000
iterations/s with 4 cameras and 3 people. A room at 15 fps needs 15 steps/s, so the CPU cost
of a whole room's tracker is 15 × step (shown as "room CPU")."""
    cmd = ".venv/bin/python bench/run.py --quick --only tracker_speed"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    res = rec["results"]
    rows = [[r["people"], r["cameras"], r["races"], r["iterations_per_s"], r["step_ms"], r["per_frame_ms"], f"{r['step_ms'] * 15 / 10:.1f} %"]
            for r in res["rows"]]
    extra = (f"Same measurement standalone: `.venv/bin/python bench/bench_tracker.py speed --iterations {res['iterations']} "
             "--people 1 2 3 4 5 --cameras 2 4 8`.")
    r43 = [r for r in res["rows"] if r["people"] == 3 and r["cameras"] == 4]
    verdict = ""
    if r43:
        v = r43[0]["iterations_per_s"]
        verdict = f"Target (≥ 1000 iterations/s, 4 cameras, 3 people): {v} — **{'met' if v >= 1000 else 'not met'}**."
    return "\n\n".join([head, provenance(rec), table(["people", "cameras", "races", "iterations/s", "step (ms)", "per frame (ms)", "room CPU (one core)"], rows),
                        verdict, extra])


def s_paper_loop(rec: dict | None) -> str:
    head = """The 2009 method written the way the paper describes it, as a Python loop per individual
(`bench/baselines/paper_loop.py`: each individual projected into each camera and its mask
pixels counted one by one), against ours (`bench_tracker.speed`) on the same synthetic masks,
one core each. Speed-up = our iterations/s ÷ the loop's."""
    cmd = ".venv/bin/python bench/run.py --quick --only paper_loop"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    res = rec["results"]
    rows = [[r["people"], r["cameras"], r["races_loop"], r["loop_iterations_per_s"], r["ours_iterations_per_s"], f"**{r['speedup']:g}×**"]
            for r in res["rows"]]
    return "\n\n".join([head, provenance(rec) + f" Iterations timed: loop {res['iterations_loop']}, ours {res['iterations_ours']}.",
                        table(["people", "cameras", "races", "loop iterations/s", "ours iterations/s", "speed-up"], rows)])


def s_capture(rec: dict | None) -> str:
    head = """One core: the process is pinned to one CPU (`os.sched_setaffinity`) and OpenCV to one thread
(`cv2.setNumThreads(1)`). Frames: the simulator's `walk` scenario, camera cam1 (a person
walking through a furnished room, sensor noise), rendered before timing. One race colour
model (learnt from the walker with `boxes_from_hist`) applied in every frame with the walker's
bounding box as ROI. Processing + compression = resize, motion, HSV of the motion pixels, cell
histograms, 1 colour mask + ROI histogram, `Masks.from_frame` + `encode`, at processing
resolutions from 160x120 to 640x480 (the 320x240 renders resized: larger sizes carry upscaled
detail). Camera sources: MJPG video files at a camera's native size, decoded and resized to a
processing size 320 wide at the camera's aspect ratio (16:9 → 320x180). The largest single
frame time is the one-off median of the 9 bootstrap frames at 4 s; the timed statistics start
after the bootstrap. Standalone: `.venv/bin/python bench/bench_capture.py --frames 300`."""
    cmd = ".venv/bin/python bench/run.py --quick --only capture"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    r = rec["results"]
    p = r["processing"]
    rows = []
    for size, t in p.items():
        rows.append([f"ms per frame, processing + compression at {size}", (f"mean {t['mean_ms']:.2f}, median {t['median_ms']:.2f}, "
                     f"p95 {t['p95_ms']:.2f}, max {t['max_ms']:.1f}"), "≤ 1.5 ms" if size == "320x240" else ""])
    streams = r["file_streams"]
    if "frames_per_s" in streams:  # results of a run before several source sizes were measured
        streams = {"640x480": streams}
    for size, f in streams.items():
        w, h = (int(v) for v in size.split("x"))
        rows.append([f"{size} MJPG file (`file://`, FFmpeg decode) decoded + processed at 320x{round(320 * h / w)}",
                     f"{f['frames_per_s']} frames/s = {f['streams_15fps']:g} streams of 15 fps on one core",
                     "≥ 8 streams" if size == "640x480" else ""])
    b = r["bus"]
    rows.append(["bus bytes per camera, 320x240 @ 15 fps (motion + histograms + 1 race mask + header)",
                 f"{b['bytes_per_message']} B/message = {b['bytes_per_s'] / 1000:.1f} KB/s", "≤ 30 KB/s"])
    return "\n\n".join([head, provenance(rec) + f" Frames: {r['frames']} (timed from frame {r['timed_from_frame']}).",
                        table(["what", "result", "target"], rows)])


def s_crossing(rec: dict | None) -> str:
    head = """Two views place a person only across their sight lines. `eldercare calibrate report` marks the
floor seen only by cameras whose sight lines cross there, on the floor plan, at under 30° (two
cameras facing each other across the room, or side by side on one wall looking along it:
`crossing_grid` in `services/calibrate/report.py`) and warns when that is over 5 % of the floor.
This is what such a floor costs: the library's `walk` with two of its four corner cameras,
opposite (cam1 and cam3: the room's diagonal is one line) or on one wall (cam1 and cam2), and with
all four, through capture and the tracker; each scored frame's 3D error (the nearest track to the
walker's torso, within 0.75 m as in the accuracy table; else not tracked) in the band of the crossing
angle at where the walker is (first 2 s not scored).
Standalone: `.venv/bin/python bench/bench_crossing.py --scenario walk --seconds 20`."""
    cmd = ".venv/bin/python bench/run.py --quick --only crossing"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    if not rec["results"]["rows"]:
        return head + "\n\n" + provenance(rec) + "\n\nNo rows."
    rows = []
    for r in rec["results"]["rows"]:
        cells = [f"{cm(b['median_error_m'])} / {cm(b['p95_error_m'])}, {pct(b.get('tracked_fraction'))} of {b['frames']}" if b["frames"] else "–"
                 for b in r["bands"]]
        rows.append([f"{r['setup']} ({', '.join(r['cameras'])})", f"{cm(r['median_error_m'])}, {pct(r.get('tracked_fraction'))}", *cells])
    bands = [f"{b['from_deg']:g}-{b['to_deg']:g}°" for b in rec["results"]["rows"][0]["bands"]]
    parts = [head, provenance(rec), stale_line({**rec, "section": "crossing"}),
             table(["cameras", "median, tracked: all frames", *[f"{b}: median / p95, tracked of frames" for b in bands]], rows)]
    return "\n\n".join(x for x in parts if x)


def s_setups(rec: dict | None) -> str:
    head = """Library scenarios varied where the library does not vary them (`bench/variants.py`), each
through capture, the tracker and the alarm engine with a 10 s dwell, and judged by what the product
promises: a fall scenario gets a confirmed fall alarm at or after the faller reached the floor
("detected", with the delay floor → confirmed, which contains the dwell), any other scenario none
("no alarm"). Cameras: the four upper corners of the library, three of them, two on one wall, two
in opposite corners (facing: see the section above), all four at 640×480, all four 0.4 m lower with
a 70° lens, all four JPEG-compressed at quality 40 with sensor noise 6, and all four with sensor noise 6
alone (capture then leaves the frame difference's specks out of motion). People: fall-forward's
faller changed in height, build, clothes (in the wall's and the floor's colours), the fall's speed
and where and how she falls. Each cell: the verdict; the median 3D error and the share of frames the
person is tracked, scored as the accuracy table is. Not part of
a quick `make bench` (about 10 minutes): `make bench-full` runs it, or the command below."""
    cmd = ".venv/bin/python bench/run.py --quick --only setups"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    res = rec["results"]
    verdict = lambda r: ("detected, " + f"{r['delay_s']:g} s" if r["ok"] else "**MISSED**") if r["expect_fall"] else ("no alarm" if r["ok"] else "**FALSE ALARM**")
    cams = [r for r in res["rows"] if r["variant"] == "cameras"]
    scenes = list(dict.fromkeys(r["scenario"] for r in cams))
    by = {(r["setup"], r["scenario"]): r for r in cams}
    cell = lambda r: f"{verdict(r)}; {cm(r['median_error_m'])}, {pct(r.get('tracked_fraction'))}"
    t1 = [[setup, *[cell(by[(setup, n)]) if (setup, n) in by else "–" for n in scenes]] for setup in dict.fromkeys(r["setup"] for r in cams)]
    people = [r for r in res["rows"] if r["variant"] == "person"]
    t2 = [[r["person"], verdict(r), cm(r["median_error_m"]), pct(r.get("tracked_fraction"))] for r in people]
    ok = sum(r["ok"] for r in res["rows"])
    parts = [head, provenance(rec), stale_line({**rec, "section": "setups"}), f"**{ok} of {len(res['rows'])} runs kept the promise.**"]
    parts = [x for x in parts if x]
    if t1:
        parts.append(table(["cameras", *scenes], t1))
    if t2:
        parts.append(table(["fall-forward's faller", "verdict", "median 3D error", "tracked"], t2))
    return "\n\n".join(parts)


def s_restarts(rec: dict | None) -> str:
    head = """The restart rows of the accuracy table (`SCENARIO@S`: the cameras start S s into the scene, with
someone in the room whom capture's first background holds), each run to the end of its scene under
a setup or a person the library does not have (`bench/variants.py`: three cameras, sensor noise of 6
grey levels, JPEG at quality 40 with that noise, a 1.50 m and a 1.92 m broad person, clothes in the
room's colours; the person changed is the scene's first: the one whose ghost it is), with the quick mode's dwell, and judged by issue 24's
bounds: no track off every body (a ghost or phantom) for more than 2 s, no fall alarm (no restart
scene has a fall), duplicate tracks on someone's body 1 s at most in all. The same rows under the
library's own setup are the accuracy table's. Each cell: the longest phantom, the duplicate-track
time and the p95 3D error; a broken bound in bold. Not part of a quick `make bench` (about 10
minutes): `make bench-full` runs it, or the command below."""
    cmd = ".venv/bin/python bench/run.py --quick --only restarts"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    res = rec["results"]
    rows = res["rows"]
    lim_p, lim_d = res.get("max_phantom_s", 2.0), res.get("max_duplicate_s", 1.0)
    bold = lambda text, broken: f"**{text}**" if broken else text  # noqa: E731

    def cell(r: dict) -> str:
        phantom, duplicate = r["longest_phantom_s"], r["duplicate_track_s"]
        alarm = ""
        if r["confirmed_t"] and not r["expect_fall"]:
            alarm = "; **FALL ALARM at " + ", ".join(f"{t:g}" for t in r["confirmed_t"]) + " s**"
        return f"{bold(f'{phantom:g} s', phantom > lim_p)} / {bold(f'{duplicate:g} s', duplicate > lim_d)} / {cm(r['p95_error_m'])}{alarm}"
    scenes = list(dict.fromkeys(r["scenario"] for r in rows))
    kinds = list(dict.fromkeys(r["variant"] for r in rows))
    by = {(r["variant"], r["scenario"]): r for r in rows}
    t = [[v, *[cell(by[(v, n)]) if (v, n) in by else "–" for n in scenes]] for v in kinds]
    ok = sum(r["ok"] for r in rows)
    alarms = sum(bool(r["confirmed_t"]) and not r["expect_fall"] for r in rows)
    parts = [head, provenance(rec), stale_line({**rec, "section": "restarts"}),
             f"**{ok} of {len(rows)} runs kept the bounds; {alarms} raised a fall alarm.**",
             table(["setup or person", *[f"{n}: phantom / duplicates / p95" for n in scenes]], t)]
    return "\n\n".join(x for x in parts if x)


def s_simulator(rec: dict | None) -> str:
    head = """Frames per second of one simulated camera at 320×240 on one core (`OMP_NUM_THREADS=1`,
`cv2.setNumThreads(1)`): ray-cast people (16 capsules each, z-tested against the pre-rendered
room), shading, light level, vignetting and sensor noise; the static room is rendered once per
camera before timing. Target ≥ 60 frames/s with two people. "CPU" is frames per second of
process CPU time, which stays meaningful when the machine is shared; "wall" is what the loaded
machine gave. Standalone: `.venv/bin/python bench/bench_sim.py --scenario cross-3 --start 8`
(`--truth` adds the ground truth of all 4 cameras)."""
    cmd = ".venv/bin/python bench/run.py --quick --only simulator"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    rows = [[r["scenario"] + (" + truth" if r["truth"] else ""), r["people"], r["frames"], r["fps_cpu"], r["fps_wall"]] for r in rec["results"]["rows"]]
    return "\n\n".join([head, provenance(rec), table(["scenario", "people in view", "frames", "frames/s (CPU)", "frames/s (wall)"], rows)])


def s_alarm(rec: dict | None) -> str:
    head = """Cost of the alarm core per tracker iteration (one room, synthetic noisy tracks at 15 Hz, one
of them falling) and of committing one alarm change to SQLite (WAL, `synchronous=FULL`) — the
commit comes before the publish, so it bounds how fast an alarm goes out. Standalone:
`.venv/bin/python bench/bench_alarm.py --people 4`."""
    cmd = ".venv/bin/python bench/run.py --quick --only alarm"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    rows = []
    for r in rec["results"]["rows"]:
        o, c = r["observe_ms"], r["record_ms"]
        rows.append([r["people"], r["iterations"], f"{o['median'] * 1000:.0f} µs", f"{o['p95'] * 1000:.0f} µs", f"{o['max']:.1f} ms",
                     f"{c['median']:.2f} ms", f"{c['p95']:.2f} ms", f"{o['median'] * 15 / 10:.2f} %"])
    return "\n\n".join([head, provenance(rec), table(["tracks", "iterations", "`observe` median", "p95", "max", "`store.record` median", "p95",
                                                      "one core at 15 iterations/s"], rows)])


def s_notify(rec: dict | None) -> str:
    head = """Time from a confirmed alarm event published on the bus to the first request reaching Twilio
(here the fake Twilio of the tests on 127.0.0.1), through a real Zenoh router and the real
`eldercare notify` process: bus → core → outbox row written (SQLite WAL, `synchronous=FULL`)
→ sender thread → twilio client → HTTP. Target ≤ 1 s. Standalone:
`.venv/bin/python bench/bench_notify.py --alarms 30`."""
    cmd = ".venv/bin/python bench/run.py --quick --only notify"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    r = rec["results"]
    return "\n\n".join([head, provenance(rec), table(["alarms", "median", "p95", "max", "target"],
                                                      [[r["alarms"], f"{r['median_ms']} ms", f"{r['p95_ms']} ms", f"{r['max_ms']} ms", "≤ 1000 ms"]])])


def s_system(rec: dict | None) -> str:
    head = """The demo's site (`services/demo/site.py`: one room, 4 simulated cameras playing `fall-forward`
in real time at 15 fps, 320x240) as real processes — `eldercare router`, `capture` × 4,
`tracker`, `alarm`, `notify` — through a real Zenoh router, notify sending SMS and call to the
fake Twilio of the tests (`tests/helpers/fake_twilio.py`). Peak resident memory is `VmHWM` of
/proc/PID/status at the end of the run; CPU is user + system time over the run ÷ wall time
(captures: including their start-up, the 4 s background bootstrap and **rendering the simulated
camera**, which runs inside the capture process: about 5-8 ms of each frame, see Simulator). Bus bytes: a Zenoh
client subscribed to `**` on the router counts every payload. End-to-end latency: the first
Twilio request minus the wall time at which the faller reached the floor (scenario start = the
first masks message on the bus, plus the simulator's `reached_floor` time), minus the dwell.
"Rooms per 2-core box" here is only 2 cores ÷ this room's CPU, simulator rendering included;
the measured number of rooms is in the next section."""
    cmd = ".venv/bin/python bench/run.py --quick --only system"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    r = rec["results"]
    body = [head, provenance(rec) + f" Dwell {r['dwell_s']:g} s, {r['seconds']:g} s of scenario."]
    rows = [[p["name"], f"{p['vmhwm_mb']:.0f} MB", "–" if p.get("target_mb") is None else f"≤ {p['target_mb']:.0f} MB",
             "–" if p.get("ok") is None else ("met" if p["ok"] else "**not met**"), f"{p['cpu_share'] * 100:.1f} %"] for p in r["processes"]]
    body.append(table(["process", "peak RSS (VmHWM)", "target", "", "CPU (one core)"], rows))
    body.append(f"**Whole-room CPU cost** (4 captures + tracker + alarm + notify): {r['room_cpu_cores'] * 100:.0f} % of one core "
                f"→ {r['rooms_per_2_cores_estimate']:g} rooms of 4 simulated cameras per 2 cores (simulator included; measured without it: "
                "next section).")
    bw = [[k, v["messages"], f"{v['bytes_per_s'] / 1000:.1f} KB/s"] for k, v in r["bandwidth"].items()]
    body.append(f"**Bus bandwidth of the room**: {r['bus_bytes_per_s'] / 1000:.1f} KB/s in all (masks of 4 cameras, colour models, "
                "tracks, alarms, service status):\n\n" + table(["key (kind)", "messages", "bytes/s"], bw))
    lat = r.get("latency")
    if lat:
        body.append(f"**End-to-end latency** fall (reached the floor) → first Twilio request: {lat['fall_to_first_request_s']:g} s with "
                    f"a dwell of {r['dwell_s']:g} s = **{lat['minus_dwell_s'] * 1000:.0f} ms beyond the dwell** "
                    f"({lat['requests']} Twilio requests).")
    else:
        body.append("**End-to-end latency: FAILED** — no Twilio request reached the fake Twilio during the run.")
    return "\n\n".join(body)


def s_scale(rec: dict | None) -> str:
    head = """How many rooms of 4 cameras at 320×240, 15 fps this machine sustains in real time, measured:
`bench/bench_scale.py` deploys the site as processes on this box — one `eldercare router`, one
`alarm`, one `notify` (console, dry run), and per room one `tracker` and 4 `capture`s — and
adds rooms until one is not sustained. The cameras are MJPG video files rendered beforehand
from the simulator's `cross-2` (two people walking and crossing: motion in every camera all
the time), read by the captures' `file://` source paced at 15 fps and looped; every room plays
the same videos, so no simulator runs during the test. A Zenoh client on the router (as a
dashboard would be) listens to every masks and tracks message for the measured window, after
the cameras' background learning and a settling time. **Sustained** = every camera publishes
≥ 95 % of 15 masks/s, every tracker steps at ≥ 95 % of 15 Hz, and the 95th percentile of both
lags is ≤ 250 ms. Masks lag: arrival on the bus − the frame's capture time (processing +
compression + bus); tracks lag: arrival − the start of the tracker's step (its step time +
bus). CPU: user + system time of each process over the window ÷ its length. Standalone:
`.venv/bin/python bench/bench_scale.py --rooms 1 2 3`."""
    cmd = ".venv/bin/python bench/run.py --quick --only scale"
    bad = failure(rec, cmd)
    if bad:
        return head + "\n\n" + bad
    r = rec["results"]
    rows = [[x["rooms"], x["cameras"], f"{x['masks_fps_min']:g} / {x['masks_fps_mean']:g}", f"{x['tracks_hz_min']:g} / {x['tracks_hz_mean']:g}",
             f"{x['masks_lag_ms_median']:g} / {x['masks_lag_ms_p95']:g} ms", f"{x['tracks_lag_ms_median']:g} / {x['tracks_lag_ms_p95']:g} ms",
             x["frames_dropped"], f"{x['capture_ms_per_frame']:g} ms", f"{x['tracker_step_ms']:g} ms", f"{x['cpu_cores_total']:g}",
             ", ".join(f"{k} {v:g}" for k, v in x["cpu_cores_by_kind"].items()), "**yes**" if x["realtime"] else "no"] for x in r["rows"]]
    peak = {}
    for x in r["rows"]:
        for k, v in x["rss_mb_max_by_kind"].items():
            peak[k] = max(peak.get(k, 0.0), v)
    cores = (rec.get("machine") or {}).get("cores", "?")
    return "\n\n".join([
        head, provenance(rec) + f" {r['rows'][0]['seconds'] if r['rows'] else '?'} s measured per row.",
        table(["rooms", "cameras", "masks/s per camera (min / mean)", "tracks/s per room (min / mean)", "masks lag (median / p95)",
               "tracks lag (median / p95)", "frames dropped", "capture ms/frame", "tracker ms/step", "CPU (cores)", "CPU by process kind",
               "real time"], rows),
        f"**{r['rooms_sustained']} room(s) of 4 cameras sustained in real time on this {cores}-core machine** "
        f"(the next row, if shown, is the first that was not). Peak RSS over the runs: "
        + ", ".join(f"{k} {v:.0f} MB" for k, v in sorted(peak.items())) + "."])


def s_bus_security(rec: dict | None) -> str:
    head = """A real router (`eldercare router --config`, its own process) per configuration, made from what
`eldercare deploy bus-secrets` and `eldercare deploy ca` generate for the example site; a
`capture.living.cam1` session puts payloads of the mean masks message's size (Capture above) on
its masks key at a fixed rate, a `tracker.living` session in the same process receives them;
latency = arrival - send on one clock; router CPU = the router process's user+system time over
the run, in % of one core. `tcp`: no authentication, no access control; `tcp+auth+acl`: the
generated configuration (user/password for every session, default-deny access control);
`tls`: TLS between sessions and router, nothing else; `tls+auth+acl`: both. Each run appends
to `bench/results/bus_security.json` (not part of `make bench`: it needs `openssl`). Commands:

    .venv/bin/python bench/bench_bus_security.py --seconds 10 --json bench/results/bus_security.json
    .venv/bin/python bench/bench_bus_security.py --rate 2000 --seconds 5 --json bench/results/bus_security.json"""
    bad = failure(rec, ".venv/bin/python bench/bench_bus_security.py --seconds 10 --json bench/results/bus_security.json")
    if bad:
        return head + "\n\n" + bad
    runs = rec.get("runs") or []
    rows, n_of = [], {}
    for run in runs:
        key = (run["rate"], run["seconds"])
        n_of[key] = n_of.get(key, 0) + 1
        for i, x in enumerate(run["results"]):
            what = f"{run['rate']:g}/s, {run['seconds']:g} s, {run['bytes']} B (run {n_of[key]}, {run.get('date', '?')}, load {run.get('load_avg', '?')})" if i == 0 else ""
            rows.append([what, x["mode"], f"{x['received']}/{x['sent']}", f"{x['latency_ms_median']:.2g}", f"{x['latency_ms_p95']:.2g}",
                         f"{x['latency_ms_p99']:.2g}", f"{x['router_cpu_pct']:.1f}%"])
    spans = []
    for mode in dict.fromkeys(x["mode"] for run in runs for x in run["results"]):
        meds = [x["latency_ms_median"] for run in runs for x in run["results"] if x["mode"] == mode]
        cpu = [x["router_cpu_pct"] for run in runs for x in run["results"] if x["mode"] == mode and run["rate"] <= 200]
        spans.append(f"`{mode}` median {min(meds):.2g} to {max(meds):.2g} ms" + (f", router CPU at ≤ 200/s {min(cpu):.1f} to {max(cpu):.1f}%" if cpu else ""))
    lost = sum(x["sent"] - x["received"] for run in runs for x in run["results"])
    tail = ("Over all runs: " + "; ".join(spans) + f". Messages lost: {lost} in all (masks are published with DROP congestion "
            "control, as capture does). Authentication is paid once per session (at connection); the access-control check and "
            "TLS are per message. On a shared machine the tails (p95, p99) are other jobs' scheduling: compare them between "
            "runs of one configuration before reading a cost into them.")
    return "\n\n".join([head, (rec.get("note") or "") + ".", table(["rate", "configuration", "received", "median ms", "p95 ms", "p99 ms", "router CPU"], rows), tail])


def s_pictures(rec: dict | None) -> str:
    pngs = sorted(PICTURES.glob("*.png")) if PICTURES.exists() else []
    head = """Per scenario, `docs/bench/<scenario>.png` (`bench/plots.py`, drawn with OpenCV from the traces
in `bench/results/traces/`): left, the top view of the room with the ground truth torso path
(grey), our tracks (colour per track id) and the triangulation baseline (thin, dotted);
right, height over time — truth, ours and the baseline — with the fall alarm's states as
bands (suspected yellow, confirmed red, cancelled/resolved green) and the moment the
faller reached the floor as a vertical line."""
    if not pngs:
        return head + "\n\n**No pictures yet**: `.venv/bin/python bench/plots.py`."
    return head + "\n\n" + "\n".join(f"- [{p.stem}](bench/{p.name})" for p in pngs) + "\n\n" + "\n".join(
        f"![{p.stem}](bench/{p.name})" for p in pngs[:4])


RENDER = {"accuracy": s_accuracy, "falls": lambda rec: s_falls(rec), "capture_option": s_capture_option, "tracker_speed": s_tracker_speed, "paper_loop": s_paper_loop,
          "capture": s_capture, "simulator": s_simulator, "crossing": s_crossing, "setups": s_setups, "restarts": s_restarts, "alarm": s_alarm, "notify": s_notify, "system": s_system, "scale": s_scale,
          "bus_security": s_bus_security, "pictures": s_pictures}
SOURCE = {"falls": "accuracy"}  # sections rendered from another section's results


def render(results: dict[str, dict], run: dict | None = None) -> str:
    out = ["# Benchmarks", "",
           ("Generated by `make bench` (`bench/run.py --quick`; `make bench-full` for `--full`) from `bench/results/*.json` "
            "by `bench/report.py` — do not edit by hand: the prose lives in `bench/report.py`. Every table names the "
            "command that reproduces it, its mode, date and machine."), ""]
    if run:
        out += [f"Last run: `{run.get('command')}` on {run.get('date')}, {run.get('wall_s')} s"
                + (f"; **failed sections: {', '.join(run['failed'])}**" if run.get("failed") else "") + ".", ""]
    machines = {json.dumps(r.get("machine"), sort_keys=True): r.get("machine") for r in results.values() if r.get("machine")}
    if machines:
        rows = [[m.get("cpu"), m.get("cores"), m.get("memory_gb"), m.get("python"), m.get("numpy"), m.get("opencv"), m.get("zenoh"), m.get("os")]
                for m in {json.dumps({k: v for k, v in m.items() if k != "load_avg"}, sort_keys=True): m for m in machines.values()}.values()]
        out += [("Machines the results below ran on (a shared 2-core development VM: other jobs run on the other core, so "
                 "timings vary by up to about 2x between runs):"), "",
                table(["CPU", "cores", "memory (GB)", "Python", "numpy", "OpenCV", "zenoh", "OS"], rows), ""]
    for key, title in SECTIONS:
        rec = results.get(SOURCE.get(key, key))
        try:
            text = RENDER[key](rec)
        except Exception as e:  # noqa: BLE001 - a broken result file must not hide the others
            text = f"**FAILED to render** from bench/results/{SOURCE.get(key, key)}.json: `{type(e).__name__}: {e}`"
        out += [f"## {title}", "", text, ""]
    return "\n".join(out).rstrip() + "\n"


def write(path: Path, run: dict | None = None, directory: Path = RESULTS) -> str:
    text = render(load_results(directory), run)
    Path(path).write_text(text)
    return text


if __name__ == "__main__":
    write(ROOT / "docs" / "BENCHMARKS.md")
    print("wrote docs/BENCHMARKS.md", file=sys.stderr)
