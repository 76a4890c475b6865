"""The scale bench (bench/bench_scale.py): its real-time judgement, and one real room over a real router."""
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import bench_scale, report
from services.common.messages import encode
from services.common.schema import Tracks

CAMS = ["cam1", "cam2"]


def window(masks_fps: dict[str, float], tracks_hz: float, lag_s: float = 0.01, seconds: float = 10.0) -> dict:
    out = {}
    for cam, fps in masks_fps.items():
        ts = np.arange(0, seconds, 1 / fps)
        out[f"eldercare/{bench_scale.SITE_ID}/room0/cam/{cam}/masks"] = [(t + lag_s, t) for t in ts]
    ts = np.arange(0, seconds, 1 / tracks_hz)
    out[f"eldercare/{bench_scale.SITE_ID}/room0/tracks"] = [(t + lag_s, t) for t in ts]
    return out


def judge(win: dict) -> dict:
    stats = {"tracker-room0": {"cpu_s": 2.0, "vmhwm_mb": 120.0}, "capture-room0-cam1": {"cpu_s": 1.0, "vmhwm_mb": 110.0}}
    return bench_scale.summarise(1, CAMS, win, 10.0, stats, {}, {"capture-room0-cam1": {"frames_dropped": 0, "ms_per_frame": 1.5}},
                                 {"tracker-room0": 6.0})


def test_a_room_at_full_rate_with_short_lags_is_real_time():
    row = judge(window({"cam1": 15.0, "cam2": 15.0}, 15.0))
    assert row["realtime"] and row["masks_fps_min"] == 15.0 and row["cpu_cores_by_kind"] == {"capture": 0.1, "tracker": 0.2}


@pytest.mark.parametrize("win", [
    window({"cam1": 15.0, "cam2": 12.0}, 15.0),  # one camera falls behind
    window({"cam1": 15.0, "cam2": 15.0}, 10.0),  # the tracker falls behind
    window({"cam1": 15.0, "cam2": 15.0}, 15.0, lag_s=0.4),  # everything arrives late
    {k: v for k, v in window({"cam1": 15.0, "cam2": 15.0}, 15.0).items() if "cam2" not in k},  # a camera never publishes
], ids=["slow-camera", "slow-tracker", "late", "silent-camera"])
def test_a_room_that_falls_behind_is_not_real_time(win):
    assert not judge(win)["realtime"]


def test_message_time_is_read_from_the_header():
    assert bench_scale.header_t(encode(Tracks(room="r", t_ns=1_500_000_000_250_000_000))) == pytest.approx(1_500_000_000.25)


def test_one_room_over_a_real_router_is_measured_and_reported(tmp_path):
    room = bench_scale.render_cameras(tmp_path / "cameras", seconds=3.0)
    row = bench_scale.measure(1, seconds=3.0, room_doc=room, settle_s=1.0)
    # every camera's masks and the tracker's tracks flowed over the router and were measured; how fast is the
    # benchmark's to judge (bench/bench_scale.py, docs/BENCHMARKS.md): under xdist on a loaded 2-core machine
    # the tracker ran at 4.3 Hz here, where it runs at 15 alone
    assert row["cameras"] == 4 and row["masks_fps_min"] > 0.0 and row["tracks_hz_min"] > 0.0
    assert set(row["cpu_cores_by_kind"]) == {"alarm", "capture", "notify", "router", "tracker"}
    assert 0 < row["rss_mb_max_by_kind"]["capture"] < 1000
    text = report.s_scale({"mode": "quick", "command": "c", "machine": {"cores": 2}, "results": {"rows": [row], "rooms_sustained": int(row["realtime"])}})
    assert f"{int(row['realtime'])} room(s) of 4 cameras sustained" in text
