"""docs/BENCHMARKS.md renders from a small set of results (bench/report.py), in well under a second."""
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import report

MACHINE = {"cpu": "Test CPU", "cores": 2, "memory_gb": 4, "python": "3.11", "numpy": "2", "opencv": "4", "zenoh": "1", "os": "Linux",
           "load_avg": [1.0, 1.0, 1.0]}


def rec(section, results, mode="quick"):
    return {"section": section, "mode": mode, "command": f".venv/bin/python bench/run.py --{mode} --only {section}", "date": "2025-01-01 00:00 UTC",
            "machine": MACHINE, "ok": True, "wall_s": 1.0, "results": results}


def summary(median):
    return {"median_error_m": median, "p95_error_m": 2 * median, "median_xy_error_m": median, "identity_switches": 0, "tracked_fraction": 1.0,
            "false_track_s": 0.0, "longest_false_track_s": 0.0, "track_z_by_posture": {}}


def scenario(name, fall, confirmed_t, ar_t, seconds=20.0, kept=False):
    alarms = [{"t": confirmed_t - 10, "kind": "fall", "state": "suspected", "alarm_id": "a"},
              {"t": confirmed_t, "kind": "fall", "state": "confirmed", "alarm_id": "a"}] if confirmed_t else []
    ar = [{"t": ar_t, "kind": "fall", "state": "confirmed", "alarm_id": "b"}] if ar_t else []
    row = {"scenario": name, "seed": 0, "mode": "full" if kept else "quick", "seconds": seconds, "scenario_seconds": 85.0, "dwell_s": 10.0,
           "people": 1, "expect": {"fall_alarm": fall}, "events": [{"t": 6.9, "kind": "reached_floor", "person": "anna"}] if fall else [],
           "ours": {**summary(0.05), "alarms": alarms}, "triangulation": summary(0.12), "aspect_ratio": {"cam1": ar, "cam2": []},
           "wall_s": 1.0, "date": "2025-01-01 00:00 UTC"}
    if kept:
        row["kept_from_earlier_run"] = True
    return row


def fixture():
    rows = [scenario("fall-forward", True, 17.0, 16.5), scenario("walk", False, None, None),
            scenario("lie-bed", False, None, 30.0), scenario("day-in-the-flat", False, 600.0, None, seconds=1620.0, kept=True)]
    speed = [{"people": 3, "cameras": 4, "races": 3, "iterations_per_s": 950, "step_ms": 5.6, "per_frame_ms": 4.5}]
    return {
        "accuracy": rec("accuracy", {"rows": rows, "errors": []}),
        "tracker_speed": rec("tracker_speed", {"iterations": 500, "rows": speed}),
        "paper_loop": rec("paper_loop", {"iterations_loop": 10, "iterations_ours": 500, "cameras": 4, "rows": [
            {"people": 3, "cameras": 4, "races_loop": 3, "races_ours": 3, "loop_iterations_per_s": 60.0, "ours_iterations_per_s": 990, "speedup": 16.5}]}),
        "capture": rec("capture", {"frames": 150, "timed_from_frame": 75,
                                   "processing": {"320x240": {"mean_ms": 1.1, "median_ms": 1.0, "p95_ms": 1.6, "max_ms": 30.0}},
                                   "file_streams": {"frames_per_s": 400, "streams_15fps": 26.7, "seconds": 3.0},
                                   "bus": {"bytes_per_message": 939, "bytes_per_s": 14085, "fps": 15.0}}),
        "simulator": rec("simulator", {"rows": [{"scenario": "walk", "camera": "cam1", "size": "320x240", "people": 1, "frames": 100,
                                                 "truth": False, "wall_s": 0.5, "fps_wall": 170, "fps_cpu": 190}]}),
        "alarm": rec("alarm", {"rows": [{"people": 4, "iterations": 600, "observe_ms": {"median": 0.6, "p95": 0.7, "max": 10.0},
                                         "commits": 200, "record_ms": {"median": 0.5, "p95": 0.6, "max": 2.0}}]}),
        "notify": {**rec("notify", None), "ok": False, "error": "RuntimeError: alarm bench-0: no Twilio request within 10 s"},
        "capture_option": rec("capture_option", {"capture": {"ghost_edge_ratio": 2.0}, "rows": [
            {"scenario": "walk", "seconds": 20, "defaults": summary(0.05), "option": {**summary(0.04), "longest_phantom_s": 1.5}}]}),
        "bus_security": {"section": "bus_security", "command": "bench/bench_bus_security.py", "runs": [
            {"rate": 200.0, "seconds": 10.0, "bytes": 1076, "date": "2025-01-01", "load_avg": "1.0", "results": [
                {"mode": "tcp", "sent": 2000, "received": 2000, "latency_ms_median": 0.44, "latency_ms_p95": 4.0, "latency_ms_p99": 76.0, "router_cpu_pct": 3.3},
                {"mode": "tcp+auth+acl", "sent": 2000, "received": 1990, "latency_ms_median": 0.53, "latency_ms_p95": 0.89, "latency_ms_p99": 4.7,
                 "router_cpu_pct": 4.2}]}]},
    }


def test_every_section_renders_with_its_command_and_machine_and_failures_say_so():
    text = report.render(fixture(), run={"command": ".venv/bin/python bench/run.py --quick", "date": "2025-01-01", "wall_s": 60.0, "failed": ["notify"]})
    for _, title in report.SECTIONS:
        assert f"## {title}" in text
    assert "Test CPU" in text and "OpenCV" in text
    for section in ("accuracy", "tracker_speed", "paper_loop", "capture", "simulator", "alarm"):
        assert f"bench/run.py --quick --only {section}" in text
    assert "5.0 cm / 12.0 cm" in text  # ours beside the triangulation baseline
    assert "**16.5×**" in text
    assert '| walk | 20 s | 5.0 / 10.0 / 0 / 100 % / 0.0 s | 4.0 / 8.0 / 0 / 100 % / 1.5 s |' in text  # a capture option beside the defaults
    assert "**FAILED**" in text and "no Twilio request within 10 s" in text  # a failed section is not silent
    assert "Not run yet" in text  # the system section has no results in the fixture
    assert "¹ not run by this command" in text  # day-in-the-flat was kept from an earlier full run
    assert "False alarms per simulated hour of ordinary life" in text and "ours **2.22**" in text  # 1 alarm in 27 min
    assert "| 200/s, 10 s, 1076 B (run 1, 2025-01-01, load 1.0) | tcp | 2000/2000 | 0.44 | 4 | 76 | 3.3% |" in text
    assert "|  | tcp+auth+acl | 1990/2000 | 0.53 | 0.89 | 4.7 | 4.2% |" in text and "Messages lost: 10 in all" in text


def test_fall_metrics_count_detections_false_alarms_and_delays():
    m = report.fall_metrics(report.fall_rows(fixture()["accuracy"]["results"]["rows"]))
    ours, cam1 = m["ours"], m["aspect_ratio cam1"]
    assert (ours["sensitivity"], ours["specificity"], ours["median_delay_s"], ours["false_alarms"]) == (1.0, 2 / 3, 10.1, 1)
    assert (cam1["sensitivity"], cam1["specificity"], cam1["false_alarms"]) == (1.0, 2 / 3, 1)
    assert m["aspect_ratio cam2"]["sensitivity"] == 0.0 and m["aspect_ratio cam2"]["specificity"] == 1.0
    assert m["aspect_ratio any camera"]["sensitivity"] == 1.0


def test_write_reads_the_result_files(tmp_path):
    for k, v in fixture().items():
        (tmp_path / f"{k}.json").write_text(json.dumps(v))
    (tmp_path / "broken.json").write_text("{")
    out = tmp_path / "BENCHMARKS.md"
    report.write(out, directory=tmp_path)
    assert out.read_text().startswith("# Benchmarks")


def test_the_restarts_table_marks_each_broken_bound_and_counts_the_ghost_alarms():
    row = lambda name, variant, phantom, dup, alarms=(), ok=True: {  # noqa: E731
        "scenario": name, "variant": variant, "seed": 0, "ok": ok, "expect_fall": False, "confirmed_t": list(alarms),
        "longest_phantom_s": phantom, "duplicate_track_s": dup, "median_error_m": 0.03, "p95_error_m": 0.1, "tracked_fraction": 0.6}
    rows = [row("lie-bed@20", "three cameras", 0.4, 0.0), row("lie-bed@20", "1.50 m", 2.4, 0.0, ok=False),
            row("stand-restart-go@5", "three cameras", 1.9, 1.2, ok=False), row("stand-restart-go@5", "1.50 m", 4.9, 0.0, [31.6], ok=False)]
    text = report.s_restarts({**rec("restarts", {"max_phantom_s": 2.0, "max_duplicate_s": 1.0, "rows": rows}),
                              "code": {"commit": "abc1234" + "0" * 33, "modified": True}})
    assert "**1 of 4 runs kept the bounds; 1 raised a fall alarm.**" in text
    assert "| three cameras | 0.4 s / 0 s / 10.0 cm | 1.9 s / **1.2 s** / 10.0 cm |" in text
    assert "| 1.50 m | **2.4 s** / 0 s / 10.0 cm | **4.9 s** / 0 s / 10.0 cm; **FALL ALARM at 31.6 s** |" in text
    assert "Not run yet" in report.s_restarts(None)


def test_a_restart_row_keeps_the_bounds_only_without_a_long_phantom_long_duplicates_or_a_ghost_alarm():
    from bench.bench_setups import keeps_bounds
    assert keeps_bounds(2.0, 1.0, False, [])
    assert not keeps_bounds(2.07, 0.0, False, [])
    assert not keeps_bounds(0.0, 1.07, False, [])
    assert not keeps_bounds(0.0, 0.0, False, [31.6])
    assert keeps_bounds(0.0, 0.0, True, [31.6]) and not keeps_bounds(0.0, 0.0, True, [])


def test_the_setups_table_says_which_runs_broke_the_promise():
    rows = [{"variant": "cameras", "scenario": "fall-forward", "setup": "four corners", "expect_fall": True, "ok": True, "delay_s": 10.0,
             "median_error_m": 0.03},
            {"variant": "cameras", "scenario": "walk", "setup": "two, facing", "expect_fall": False, "ok": False, "delay_s": None,
             "median_error_m": 0.3},
            {"variant": "person", "person": "1.45 m", "scenario": "fall-forward", "setup": "four corners", "expect_fall": True, "ok": False,
             "delay_s": None, "median_error_m": 0.05}]
    text = report.s_setups({**rec("setups", {"dwell_s": 10.0, "rows": rows}), "code": {"commit": "abc1234" + "0" * 33, "modified": True}})
    assert "**1 of 3 runs kept the promise.**" in text
    assert "detected, 10 s; 3.0 cm" in text and "**FALSE ALARM**; 30.0 cm" in text and "| 1.45 m | **MISSED** | 5.0 cm |" in text
    assert "on commit abc1234 with uncommitted changes to the code" in text
    assert "Not run yet" in report.s_setups(None)


def test_a_section_whose_numbers_are_numpy_scalars_is_still_recorded(tmp_path, monkeypatch):
    import numpy as np

    from bench import run

    monkeypatch.setattr(run, "RESULTS", tmp_path)
    monkeypatch.setitem(run.SECTIONS, "numpy_section", lambda mode: {"rows": [{"ok": np.bool_(True), "x": np.float32(0.5),
                                                                                 "v": np.arange(3)}]})
    rec = run.run_section("numpy_section", "quick", "cmd")
    assert rec["ok"] and "error" not in rec
    saved = json.loads((tmp_path / "numpy_section.json").read_text())
    assert saved["results"]["rows"] == [{"ok": True, "x": 0.5, "v": [0, 1, 2]}]
