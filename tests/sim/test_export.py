import json

import cv2
import numpy as np
import pytest

from services.cli import main
from services.common.camera import Camera
from services.common.config import load_site
from services.sim.export import render_scenario
from services.sim.world import Simulation


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    summary = render_scenario("fall-forward", out, seed=0, duration_s=8.0)
    return out, summary


def _frames(path):
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened()
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames


def test_render_writes_videos_calibrations_site_and_truth(rendered):
    out, summary = rendered
    assert summary.frames == 120
    for cam in ("cam1", "cam2", "cam3", "cam4"):
        frames = _frames(out / f"{cam}.avi")
        assert len(frames) == 120 and frames[0].shape == (240, 320, 3)
        assert (out / "calibration" / f"{cam}.yaml").is_file()
    truth = [json.loads(line) for line in (out / "truth.jsonl").read_text().splitlines()]
    assert len(truth) == 120 and truth[90]["frame"] == 90 and truth[90]["t"] == pytest.approx(6.0)
    person = truth[119]["people"][0]
    assert set(person) == {"id", "torso", "centroid", "head", "posture", "on_floor", "in_room", "visible"}
    assert person["on_floor"] and person["posture"] == "on_floor"
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    assert [e["kind"] for e in events] == ["fall_start", "reached_floor"] and events[0]["t"] == pytest.approx(6.0)


def test_the_site_file_loads_and_its_cameras_match_the_simulation(rendered):
    out, _ = rendered
    site = load_site(out / "site.yaml")
    room = site.rooms[0]
    assert [c.id for c in room.cameras] == ["cam1", "cam2", "cam3", "cam4"]
    assert room.bounds.max == (6.0, 4.0, 2.7)
    sim = Simulation("fall-forward")
    for c in room.cameras:
        assert (out / c.source).is_file() and c.realtime is False
        cam = site.camera_model(room.id, c.id)
        np.testing.assert_allclose(cam.K, sim.camera(c.id).K)
        np.testing.assert_allclose(cam.tvec, sim.camera(c.id).tvec, atol=1e-9)


def test_the_calibration_reprojects_truth_onto_the_person_in_every_view(rendered):
    out, _ = rendered
    truth = [json.loads(line) for line in (out / "truth.jsonl").read_text().splitlines()]
    for cam_id in ("cam1", "cam2", "cam3", "cam4"):
        cam = Camera.load(out / "calibration" / f"{cam_id}.yaml")
        frames = _frames(out / f"{cam_id}.avi")
        for i in (0, 45, 80):
            torso = np.array(truth[i]["people"][0]["torso"])
            u, v = np.round(cam.project(torso[None]).uv[0]).astype(int)
            b, g, r = np.median(frames[i][v - 1:v + 2, u - 1:u + 2].reshape(-1, 3), axis=0)
            assert r > g + 60 and r > b + 60, (cam_id, i, (b, g, r))  # the red shirt


def test_cli_lists_and_renders(tmp_path, capsys):
    assert main(["sim", "list"]) == 0
    listing = capsys.readouterr().out
    assert "fall-forward" in listing and "night-ir" in listing
    assert main(["sim", "render", "night-ir", str(tmp_path / "o"), "--duration", "0.4", "--cameras", "cam1", "--seed", "2"]) == 0
    assert len(_frames(tmp_path / "o" / "cam1.avi")) == 6
    assert not (tmp_path / "o" / "cam2.avi").exists()
    assert len(load_site(tmp_path / "o" / "site.yaml").rooms[0].cameras) == 1


def test_cli_reports_bad_scenarios_and_cameras(tmp_path, capsys):
    assert main(["sim", "render", "no-such-scenario", str(tmp_path / "o")]) == 2
    assert "scenario file not found" in capsys.readouterr().err
    assert main(["sim", "render", "walk", str(tmp_path / "o"), "--cameras", "cam7", "--duration", "0.2"]) == 2
    assert "no camera cam7" in capsys.readouterr().err


@pytest.mark.parametrize("codec", ["FFV1", "mp4v"])
def test_other_codecs_play_back(tmp_path, codec):
    summary = render_scenario("walk", tmp_path, codec=codec, cameras=["cam2"], duration_s=0.5)
    assert len(_frames(summary.videos["cam2"])) == 8
