"""The report's checks on the installation's observations: a wrongly measured marker, a camera
whose site entry is off, thin coverage."""
import json
import shutil

import numpy as np
import pytest
import yaml

from services.calibrate.extrinsics import assess
from services.calibrate.markers import markers_from_dict
from services.calibrate.observations import load_record
from services.calibrate.report import build_report, coverage_grid, crossing_grid
from services.cli import main
from services.common.camera import Camera
from services.common.config import load_site
from services.replay.simsite import site_for_simulation

from .scene import markers_doc

WRONG = {4: (0.08, -0.05)}  # marker 4's centre written down 9.4 cm off


@pytest.fixture
def copy_of(installed, tmp_path):
    """The installed site (and its observations) in a folder of its own, to spoil."""
    shutil.copy(installed.site, tmp_path / "site.yaml")
    shutil.copytree(installed.folder / "calibration", tmp_path / "calibration")
    return tmp_path


def records(site_path, site):
    return {c.id: load_record(site_path, "living", c.id) for c in site.rooms[0].cameras}


def test_a_wrongly_measured_marker_is_flagged_and_the_cameras_stay_good(installed):
    site = load_site(installed.site)
    wrong = markers_from_dict(markers_doc(WRONG), "wrong.yaml")
    rep, _ = build_report(site, "living", records(installed.site, site), wrong)
    assert rep.verdict == "redo"
    redo = [(f.subject, f.text) for f in rep.findings if f.level == "redo"]
    assert [s for s, _ in redo] == ["marker 4"], redo
    assert "measure it again" in redo[0][1]
    item = next(i for i in rep.items if i["item"] == "marker 4")
    assert item["flagged"] and item["suspect"] and 7.0 < item["offset_cm"] < 12.0
    # where the cameras see it is where it really is
    assert np.linalg.norm(np.subtract(item["seen_at"], [3.0, 2.0, 0.0])) < 0.02
    assert all(i["offset_cm"] < 2.0 for i in rep.items if i["item"] != "marker 4")


def test_the_report_command_flags_it_too(installed, tmp_path):
    (tmp_path / "wrong.yaml").write_text(yaml.safe_dump(markers_doc(WRONG)))
    assert main(["calibrate", "report", str(installed.site), "--markers", str(tmp_path / "wrong.yaml"), "--out", str(tmp_path / "r")]) == 0
    rep = json.loads((tmp_path / "r" / "report.json").read_text())
    assert rep["verdict"] == "redo" and rep["findings"][0]["subject"] == "marker 4"
    assert "**re-measure**" in (tmp_path / "r" / "report.md").read_text()


def test_extrinsics_of_one_camera_sets_the_wrong_marker_aside(installed, copy_of, sim, capsys):
    (copy_of / "wrong.yaml").write_text(yaml.safe_dump(markers_doc(WRONG)))
    code = main(["calibrate", "extrinsics", str(copy_of / "site.yaml"), str(installed.folder / "cam1-floor.png"), "--room", "living",
                 "--camera", "cam1", "--intrinsics", str(installed.folder / "cam1.yaml"), "--markers", str(copy_of / "wrong.yaml"),
                 "--keep-images"])
    out = capsys.readouterr().out
    assert code == 0
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("marker 4"))
    assert "set aside" in line and "not used" in line
    cam = load_site(copy_of / "site.yaml").camera("living", "cam1").calibration.camera(copy_of)
    assert np.linalg.norm(cam.center - sim.camera("cam1").center) < 0.03


def test_without_the_check_the_wrong_marker_would_pull_the_camera(installed, sim):
    """The leave-one-out check matters: solving with every marker moves cam1 by more."""
    from services.calibrate.extrinsics import solve_pose

    wrong = markers_from_dict(markers_doc(WRONG), "wrong.yaml")
    rec = load_record(installed.site, "living", "cam1")
    intr = Camera.load(installed.folder / "cam1.yaml")
    naive = solve_pose(intr, rec.observation, wrong)
    robust = assess({"cam1": rec.observation}, {"cam1": intr}, wrong).poses["cam1"]
    truth = sim.camera("cam1").center
    assert np.linalg.norm(robust.center - truth) < 0.6 * np.linalg.norm(naive.center - truth)


def test_a_camera_whose_site_entry_is_off_is_to_be_redone(copy_of):
    doc = yaml.safe_load((copy_of / "site.yaml").read_text())
    cam2 = doc["rooms"][0]["cameras"][1]
    assert cam2["id"] == "cam2"
    cam2["calibration"]["tvec"][0] += 0.10  # 10 cm off, as if edited by hand or the camera knocked
    (copy_of / "site.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    site = load_site(copy_of / "site.yaml")
    rep, _ = build_report(site, "living", records(copy_of / "site.yaml", site), markers_from_dict(markers_doc(), "m"))
    assert rep.verdict == "redo"
    subjects = {f.subject for f in rep.findings if f.level == "redo"}
    assert subjects == {"camera cam2"}, rep.findings
    texts = " ".join(f.text for f in rep.findings)
    assert "run extrinsics again" in texts
    assert rep.cameras["cam2"]["site_vs_observations_cm"] > 8 and rep.cameras["cam1"]["site_vs_observations_cm"] < 1
    assert rep.cameras["cam2"]["disagreement_cm"] > 3 and rep.summary().startswith("redo camera cam2 because")


def test_two_cameras_on_one_wall_leave_the_room_thinly_covered(sim):
    site = site_for_simulation(sim, cameras=["cam1", "cam2"])
    rep, extra = build_report(site, site.rooms[0].id, {}, None)
    assert rep.verdict == "check"
    cov = next(f for f in rep.findings if f.subject == "room" and "two or more cameras" in f.text)
    assert cov.level == "warn" and 0.5 < rep.coverage["seen_by_2plus"] < 0.8
    assert rep.coverage["seen_by_1plus"] == 1.0
    # near the far wall both see the column; right under cam1 only cam2 does
    counts = extra["counts"]
    assert counts[-2, counts.shape[1] // 2] == 2 and counts[1, 1] == 1


def test_coverage_counts_the_columns_a_camera_sees_whole():
    # a camera 2.5 m up looking straight down: the 2 m high column is in view where its top is,
    # a 0.5 m high cone of the camera's field of view
    cam = Camera.look_at(np.array([2.0, 2.0, 2.5]), np.array([2.0, 2.0, 0.0]), 400, 400, hfov_deg=90.0)
    counts, xs, ys = coverage_grid({"down": cam}, (0, 0, 0), (4, 4, 2.7), cell=0.05)
    X, Y = np.meshgrid(xs, ys)
    inside = (np.abs(X - 2.0) < 0.5 - 0.03) & (np.abs(Y - 2.0) < 0.5 - 0.03)
    outside = (np.abs(X - 2.0) > 0.5 + 0.03) | (np.abs(Y - 2.0) > 0.5 + 0.03)
    assert counts[inside].min() == 1 and counts[outside].max() == 0


def test_views_whose_sight_lines_cross_at_a_shallow_angle_are_measured():
    # two cameras facing each other along y = 2: on that line their sight lines are one line (0°), off it they cross wider;
    # a third camera looking from the side makes every cell it sees a wide crossing
    a = Camera.look_at(np.array([0.1, 2.0, 2.4]), np.array([4.0, 2.0, 0.8]), 640, 480, hfov_deg=100.0)
    b = Camera.look_at(np.array([3.9, 2.0, 2.4]), np.array([0.0, 2.0, 0.8]), 640, 480, hfov_deg=100.0)
    side = Camera.look_at(np.array([2.0, 0.1, 2.4]), np.array([2.0, 4.0, 0.8]), 640, 480, hfov_deg=100.0)
    lo, hi = (0, 0, 0), (4, 4, 2.7)
    ang = crossing_grid({"a": a, "b": b}, lo, hi, cell=0.1)
    counts, xs, ys = coverage_grid({"a": a, "b": b}, lo, hi, cell=0.1)
    on = (np.abs(ys - 2.0) < 0.06)[:, None] & ((xs > 1.5) & (xs < 2.5))[None]
    assert (counts[on] == 2).all() and ang[on].max() < 4.0  # the cells 5 cm either side of it
    off = (np.abs(ys - 3.0) < 0.06)[:, None] & (np.abs(xs - 2.0) < 0.06)[None]  # 1 m off the line, midway: ~53°
    assert 45.0 < ang[off].min() < 60.0
    assert np.isnan(ang[counts < 2]).all()  # one camera or none: no crossing
    with_side = crossing_grid({"a": a, "b": b, "side": side}, lo, hi, cell=0.1)
    three = coverage_grid({"a": a, "b": b, "side": side}, lo, hi, cell=0.1)[0]
    assert with_side[on & (three == 3)].min() > 60.0


def test_two_cameras_facing_each_other_are_reported_and_four_corners_are_not(sim):
    site = site_for_simulation(sim, cameras=["cam1", "cam3"])  # opposite corners: the room's diagonal is one line
    rep, extra = build_report(site, site.rooms[0].id, {}, None)
    assert rep.coverage["seen_along_one_line"] > 0.2
    room = next(f for f in rep.findings if f.subject == "room")
    assert "sight lines cross there at under 30°" in room.text and "cam1 and cam3" in room.text
    shallow, counts = extra["shallow"], extra["counts"]
    ny, nx = shallow.shape
    assert shallow[ny // 2, nx // 2] and counts[ny // 2, nx // 2] == 2  # the middle of the room
    rep4, extra4 = build_report(site_for_simulation(sim), site.rooms[0].id, {}, None)
    assert rep4.coverage["seen_along_one_line"] == 0.0 and not extra4["shallow"].any()
    assert not any("sight lines" in f.text for f in rep4.findings)


def test_a_camera_over_a_cell_is_a_wide_crossing_and_fewer_than_two_cameras_none():
    down = Camera.look_at(np.array([2.05, 2.05, 2.5]), np.array([2.05, 2.05, 0.0]), 400, 400, hfov_deg=120.0)
    side = Camera.look_at(np.array([0.1, 2.05, 2.4]), np.array([4.0, 2.05, 0.8]), 640, 480, hfov_deg=100.0)
    lo, hi = (0, 0, 0), (4, 4, 2.7)
    ang = crossing_grid({"down": down, "side": side}, lo, hi, cell=0.1)
    _, xs, ys = coverage_grid({"down": down}, lo, hi, cell=0.1)
    i, j = int(np.argmin(np.abs(ys - 2.05))), int(np.argmin(np.abs(xs - 2.05)))
    assert ang[i, j] == 90.0  # looked down on from above: no floor-plan direction, not "along one line"
    assert np.isnan(crossing_grid({"down": down}, lo, hi, cell=0.1)).all()
    assert np.isnan(crossing_grid({}, lo, hi, cell=0.1)).all()
