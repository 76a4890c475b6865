"""The single-camera bounding-box aspect-ratio fall detector (bench/baselines/aspect_ratio.py)."""
import numpy as np
import pytest

from bench_scenes import capture_only
from bench.baselines.aspect_ratio import AspectRatioFallDetector, detect, largest_blob
from bench.baselines.common import fall_alarms
from services.alarm.lifecycle import AlarmChange
from services.common.schema import MaskFrame


def frame(w: int, h: int, cam: str = "cam1", **flags) -> MaskFrame:
    m = np.zeros((240, 320), bool)
    m[200 - h:200, 100:100 + w] = True
    return MaskFrame(cam, 0.0, 0, m, np.zeros((6, 8, 32), np.uint16), **flags)


UPRIGHT, LYING = frame(20, 80), frame(90, 25)


def test_the_largest_blob_is_the_one_measured():
    f = frame(20, 80)
    f.motion[10:14, 10:60] = True  # a smaller, wide blob elsewhere
    x, y, w, h, area = largest_blob(f.motion)
    assert (w, h, area) == (20, 80, 1600)
    assert largest_blob(np.zeros((240, 320), bool)) is None
    assert largest_blob(frame(5, 5).motion, min_area_px=100) is None


def test_lying_for_the_dwell_confirms_and_upright_again_resolves():
    det = AspectRatioFallDetector("cam1", room="living", dwell_s=5.0, getup_s=1.0)
    changes = []
    for i in range(30):
        changes += det.step(i / 10, UPRIGHT)
    assert changes == []
    for i in range(30, 100):
        changes += det.step(i / 10, LYING if i != 50 else None)  # a frame that tells nothing changes nothing
    for i in range(100, 130):
        changes += det.step(i / 10, UPRIGHT)
    assert [(c["state"], c["t"]) for c in changes] == [("suspected", 3.0), ("confirmed", 8.0), ("resolved", 11.0)]
    assert len({c["alarm_id"] for c in changes}) == 1 and all(c["started"] == 3.0 for c in changes)
    assert all(c["kind"] == "fall" and c["camera"] == "cam1" and c["room"] == "living" for c in changes)
    AlarmChange.from_json(changes[0])  # the records of our alarm engine


def test_up_before_the_dwell_cancels_and_settling_frames_are_ignored():
    det = AspectRatioFallDetector("cam1", dwell_s=5.0, getup_s=1.0)
    changes = det.step(0.0, frame(90, 25, settling=True)) + det.step(0.1, frame(90, 25, lighting_change=True))
    assert changes == [] and det.state is None
    for i in range(10, 40):
        changes += det.step(i / 10, LYING if i < 20 else UPRIGHT)
    assert [c["state"] for c in changes] == ["suspected", "cancelled"]
    with pytest.raises(ValueError, match="camera cam1 was given a frame of camera cam2"):
        det.step(5.0, frame(20, 80, cam="cam2"))
    with pytest.raises(ValueError, match="ratio must be positive"):
        AspectRatioFallDetector("cam1", ratio=0)


def test_a_simulated_fall_is_confirmed_by_a_camera_that_sees_the_body_across_and_a_walk_is_not():
    scene, frames = capture_only("fall-forward", 13.0)
    start = next(e.t for e in scene.sim.events() if e.kind == "fall_start")
    floor = next(e.t for e in scene.sim.events() if e.kind == "reached_floor")
    out = detect(((f.t, f.masks) for f in frames), scene.sim.camera_ids, dwell_s=3.0)
    confirmed = fall_alarms(out["cam2"])  # cam2 sees the body lying across its view
    assert len(confirmed) == 1 and abs(confirmed[0]["t"] - (floor + 3.0)) < 1.5, out["cam2"]
    assert start <= confirmed[0]["started"] <= floor + 0.5
    _, walk = capture_only("walk", 10.0)
    out = detect(((f.t, f.masks) for f in walk), scene.sim.camera_ids, dwell_s=3.0)
    assert all(fall_alarms(ch, None) == [] for ch in out.values()), out
