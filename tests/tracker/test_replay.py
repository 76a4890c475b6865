"""`eldercare replay` and `eldercare eval` on a rendered scenario, and the evaluator's scoring rules."""
import json

import numpy as np
import pytest
import yaml

from services.cli import main
from services.replay.evaluate import Evaluator, on_body
from services.sim.export import render_scenario

FPS = 15.0


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """fall-forward (anna reaches the floor at about 6.9 s) as video files, with a 4 s fall dwell."""
    out = tmp_path_factory.mktemp("fall")
    summary = render_scenario("fall-forward", out, seed=0, duration_s=14.0)
    doc = yaml.safe_load(summary.site.read_text())
    doc["rules"] = {"fall": {"dwell_s": 4.0}}
    summary.site.write_text(yaml.safe_dump(doc, sort_keys=False))
    return summary


def test_replay_writes_one_line_per_frame_and_the_alarm_and_eval_scores_it(rendered, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["replay", str(rendered.site), "--out", str(run), "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["frames"] == rendered.frames
    lines = [json.loads(x) for x in (run / "tracks.jsonl").read_text().splitlines()]
    assert len(lines) == rendered.frames
    assert [ln["t"] for ln in lines[:3]] == [0.0, round(1 / FPS, 4), round(2 / FPS, 4)]
    truth = [json.loads(x) for x in rendered.truth.read_text().splitlines()]
    late = lines[int(5 * FPS)]
    assert len(late["tracks"]) == 1 and {"id", "x", "y", "z"} <= set(late["tracks"][0])
    torso = truth[int(5 * FPS)]["people"][0]["torso"]
    assert np.linalg.norm(np.subtract([late["tracks"][0][k] for k in "xyz"], torso)) < 0.25

    alarms = [json.loads(x) for x in (run / "alarms.jsonl").read_text().splitlines()]
    states = [a["state"] for a in alarms if a["kind"] == "fall"]
    assert states[:2] == ["suspected", "confirmed"], alarms
    confirmed = next(a for a in alarms if a["state"] == "confirmed")
    assert {"t", "alarm_id", "kind", "state", "track_id", "x", "y", "z"} <= set(confirmed)
    assert 6.9 + 4.0 - 1.0 <= confirmed["t"] <= 6.9 + 4.0 + 2.0 and confirmed["z"] < 0.45

    assert main(["eval", str(run), "--truth", str(rendered.truth)]) == 0
    scored = json.loads((run / "eval.json").read_text())
    assert scored["median_error_m"] < 0.2 and scored["tracked_fraction"]["anna"] > 0.8 and scored["alarms"] == alarms
    ev = Evaluator()  # the same scoring as the tracker's tests and benchmarks, frame by frame
    for ln, gt in zip(lines, truth):
        ev.add(ln["t"], ln["tracks"], gt["people"])
    assert {k: v for k, v in scored.items() if k != "alarms"} == ev.score.summary()


def test_replay_and_eval_name_what_is_wrong(rendered, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["replay", str(rendered.site), "--room", "attic", "--out", str(tmp_path / "r"), "--quiet"])
    assert "attic" in str(info.value.code)
    with pytest.raises(SystemExit) as info:
        main(["eval", str(tmp_path)])
    assert "no ground truth" in str(info.value.code) and "--truth" in str(info.value.code)


LYING = {"id": "anna", "torso": [2.0, 2.0, 0.12], "centroid": [2.3, 2.0, 0.1], "head": [1.5, 2.0, 0.12], "posture": "lying"}


def test_a_second_track_on_a_lying_body_is_a_duplicate_and_one_off_it_a_phantom():
    assert on_body(np.array([3.0, 2.1, 0.15]), LYING)  # on the legs, 0.8 m from the torso
    assert not on_body(np.array([3.6, 2.0, 0.15]), LYING)  # past the feet
    assert not on_body(np.array([2.3, 2.6, 0.15]), LYING)  # beside the body
    ev = Evaluator()
    for i in range(int(4 * FPS)):
        t = 3.0 + i / FPS
        tracks = [{"id": 1, "x": 2.0, "y": 2.0, "z": 0.2}, {"id": 2, "x": 3.0, "y": 2.1, "z": 0.15}]
        if i >= 2 * FPS:
            tracks.append({"id": 3, "x": 4.5, "y": 1.0, "z": 0.8})
        ev.add(t, tracks, [LYING])
    s = ev.score.summary()
    assert s["longest_false_track_s"] == pytest.approx(4.0 - 1 / FPS, abs=0.01)  # track 2, the whole time
    assert s["duplicate_track_s"] == pytest.approx(4.0 - 1 / FPS, abs=0.1)
    assert s["longest_phantom_s"] == pytest.approx(2.0 - 1 / FPS, abs=0.01)  # track 3
    assert s["identity_switches"] == {"anna": 0}
