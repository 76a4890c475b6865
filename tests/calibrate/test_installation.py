"""The installer's whole session on simulated captures of the fall-forward room, through the CLI:
board images -> intrinsics, floor markers -> extrinsics into the site file -> report; then the
site file drives the tracker on the fall scenario."""
import json

import cv2
import numpy as np
import pytest
from helpers.simrun import run_scenario

from services.calibrate.intrinsics import read_quality
from services.common.camera import Camera
from services.common.config import load_site

from .scene import BOARD_VIEWS, SCENARIO, true_camera


def test_every_command_succeeds(installed):
    failed = [(" ".join(cmd), code) for cmd, code in installed.codes if code != 0]
    assert not failed


def test_recovered_K_is_within_one_percent(installed, sim):
    for c in sim.camera_ids:
        K = Camera.load(installed.folder / f"{c}.yaml").K
        true = true_camera(sim, c).K
        for (i, j) in ((0, 0), (1, 1), (0, 2), (1, 2)):
            assert abs(K[i, j] - true[i, j]) / true[i, j] < 0.01, (c, i, j, K[i, j], true[i, j])
        q = read_quality(installed.folder / f"{c}.yaml")
        assert q["rms_px"] < 0.2 and q["views_used"] == BOARD_VIEWS and q["board"].startswith("chessboard:9x6")


def test_cameras_are_placed_within_3_cm(installed, sim):
    site = load_site(installed.site)  # every camera now has a calibration: the site file is valid
    for c in sim.camera_ids:
        cam = site.camera(site.rooms[0].id, c).calibration.camera(installed.folder)
        err = np.linalg.norm(cam.center - sim.camera(c).center)
        assert err < 0.03, (c, err)
        # the calibration is at the capture size; the tracker gets it scaled to its 320 x 240
        assert (cam.width, cam.height) == (1280, 960)
        assert np.allclose(site.camera_model("living", c).K, sim.camera(c).K, rtol=0.01, atol=1.0)
        # what the tracker sees: room points project within a fraction of a pixel of the truth
        grid = np.mgrid[0.2:5.8:0.4, 0.2:3.8:0.4, 0:2.1:0.5].reshape(3, -1).T
        ours, true = site.camera_model("living", c).project(grid), sim.camera(c).project(grid)
        both = ours.in_image & true.in_image
        assert both.sum() > 100 and np.abs(ours.uv[both] - true.uv[both]).max() < 0.5


def test_the_site_file_keeps_its_comments_and_a_backup(installed):
    text = installed.site.read_text()
    assert "# Anna's flat" in text and "# cam3 in its corner" in text and "# the paper's minute" in text
    backup = installed.site.with_name("site.yaml.bak").read_text()
    assert "# Anna's flat" in backup and backup.count("calibration:") == 3  # before the last camera was written


def test_calibration_images_are_deleted_unless_kept(installed, sim):
    first, *rest = sim.camera_ids
    assert (installed.folder / f"{first}-floor.png").is_file()  # --keep-images
    assert len(list((installed.folder / f"{first}-board").glob("*.png"))) == BOARD_VIEWS
    for c in rest:
        assert not (installed.folder / f"{c}-floor.png").exists()
        assert not list((installed.folder / f"{c}-board").glob("*.png"))
    # what extrinsics keeps for the report is pixel coordinates, never an image
    for c in sim.camera_ids:
        rec = json.loads((installed.folder / "calibration" / f"living.{c}.observations.json").read_text())
        assert set(rec["observation"]) == {"camera", "image_size", "markers", "points"}
        assert all(np.asarray(v).shape == (4, 2) for v in rec["observation"]["markers"].values())


def test_the_report_says_good_and_maps_the_coverage(installed, sim):
    rep = json.loads((installed.report / "report.json").read_text())
    assert rep["verdict"] == "good", rep["findings"]
    assert rep["summary"].startswith("good")
    for c in sim.camera_ids:
        cam = rep["cameras"][c]
        assert cam["reprojection_rms_px"] < 1.0 and cam["intrinsics_rms_px"] < 0.2 and cam["items_seen"] >= 4
        assert cam["disagreement_cm"] < 1.0
    assert rep["agreement"]["items_shared"] >= 6 and rep["agreement"]["max_spread_cm"] < 1.0
    assert all(it["offset_cm"] < 2.0 and not it["suspect"] for it in rep["items"])
    assert rep["coverage"]["seen_by_2plus"] >= 0.95
    png = cv2.imread(str(installed.report / "coverage.png"))
    assert png is not None and png.shape[0] > 300 and png.shape[1] > 500
    md = (installed.report / "report.md").read_text()
    assert "**Verdict: good**" in md and "coverage.png" in md


@pytest.mark.timeout(120)
def test_tracking_with_the_recovered_site_is_within_2_cm_of_the_true_calibration(installed, sim):
    """The site file the commands wrote, replayed on the fall scenario (capture -> tracker, in
    process), against the same replay with the simulator's true calibrations: scored while anna
    walks in, stands and falls (2-8 s).  Not the time on the floor after: where the tracked point
    settles along a lying body varies from run to run by up to 10 cm with the true calibration
    too, so a 2 cm difference could not be seen there."""
    site = load_site(installed.site)
    recovered = {c.id: c.calibration.camera(installed.folder) for c in site.rooms[0].cameras}
    truth = run_scenario(SCENARIO, 8.0).summary
    ours = run_scenario(SCENARIO, 8.0, cameras_override=recovered).summary
    assert ours["frames"] == truth["frames"] > 80
    assert ours["tracked_fraction"]["anna"] >= truth["tracked_fraction"]["anna"] - 0.02
    # the tracker is random: with the true calibration and other seeds this median moves by about 1 cm
    assert abs(ours["median_error_m"] - truth["median_error_m"]) < 0.02, (ours, truth)
