import json

import cv2
import numpy as np
import pytest

from services.common.camera import CalibrationError, Camera


def corner_camera(dist=None, width=640, height=480):
    return Camera.look_at([0.2, 0.2, 2.6], [3.5, 2.0, 0.9], width, height, hfov_deg=80, dist=dist)


@pytest.mark.parametrize(
    "dist",
    [None, [0.1, -0.05, 0.001, -0.002, 0.01], [-0.3, 0.1, 0.0, 0.0], [0.05, 0.01, 0.001, 0.001, 0.0, 0.02, 0.0, 0.0]],
)
def test_projection_matches_cv2_project_points(dist):
    cam = corner_camera(dist)
    rng = np.random.default_rng(1)
    pts = rng.uniform([0.5, 0.5, 0.0], [7, 4, 2.5], size=(500, 3))
    ours = cam.project(pts)
    ref, _ = cv2.projectPoints(pts, cam.rvec, cam.tvec, cam.K, cam.dist)
    assert ours.in_front.all()
    np.testing.assert_allclose(ours.uv, ref.reshape(-1, 2), atol=1e-6)


def test_points_behind_camera_are_flagged():
    cam = corner_camera()
    behind = cam.center - 1.0 * (cam.R[2])  # one metre behind the optical centre
    ahead = cam.center + 3.0 * (cam.R[2])
    proj = cam.project(np.stack([behind, ahead]))
    assert proj.in_front.tolist() == [False, True]
    assert proj.in_image.tolist() == [False, True]
    # looking along the optical axis lands on the principal point
    np.testing.assert_allclose(proj.uv[1], cam.K[:2, 2], atol=1e-9)


def test_in_image_flag_follows_bounds():
    cam = corner_camera(width=320, height=240)
    rng = np.random.default_rng(2)
    pts = rng.uniform([-5, -5, -1], [12, 10, 4], size=(2000, 3))
    proj = cam.project(pts)
    u, v = proj.uv.T
    inside = proj.in_front & (u >= -0.5) & (u < 319.5) & (v >= -0.5) & (v < 239.5)
    assert np.array_equal(proj.in_image, inside)
    assert 0 < proj.in_image.sum() < len(pts)


@pytest.mark.parametrize("dist", [None, [0.1, -0.05, 0.001, -0.002, 0.01]])
def test_rays_round_trip_through_projection(dist):
    cam = corner_camera(dist)
    rng = np.random.default_rng(3)
    uv = rng.uniform([10, 10], [630, 470], size=(300, 2))
    origin, dirs = cam.rays(uv)
    np.testing.assert_allclose(origin, cam.center)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    depth = rng.uniform(0.5, 8.0, size=(300, 1))
    back = cam.project(origin + depth * dirs)
    np.testing.assert_allclose(back.uv, uv, atol=1e-3)


def test_look_at_puts_target_at_image_centre_with_z_up():
    cam = Camera.look_at([0, 0, 2.5], [3, 2, 1], 320, 240, hfov_deg=60)
    p = cam.project(np.array([[3, 2, 1], [3, 2, 1.5]]))
    np.testing.assert_allclose(p.uv[0], [159.5, 119.5], atol=1e-9)
    assert p.uv[1, 1] < p.uv[0, 1]  # higher in the world is higher in the image


def test_scaled_camera_projects_proportionally():
    cam = corner_camera(width=640, height=480)
    small = cam.scaled(320, 240)
    pts = np.random.default_rng(4).uniform([1, 1, 0], [6, 3.5, 2], size=(100, 3))
    np.testing.assert_allclose((cam.project(pts).uv + 0.5) / 2 - 0.5, small.project(pts).uv, atol=1e-9)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_calibration_file_round_trip_and_readable_by_plain_opencv(tmp_path, suffix):
    cam = corner_camera([0.1, -0.05, 0.001, -0.002, 0.01])
    path = tmp_path / f"cam1{suffix}"
    cam.save(path)
    again = Camera.load(path)
    for name in ("K", "dist", "rvec", "tvec"):
        np.testing.assert_allclose(getattr(again, name), getattr(cam, name))
    assert (again.width, again.height) == (640, 480)
    # an OpenCV user reads it with nothing but cv2
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(fs.getNode("camera_matrix").mat(), cam.K)
    assert int(fs.getNode("image_width").real()) == 640
    fs.release()
    if suffix == ".json":
        assert "camera_matrix" in json.loads(path.read_text())


def test_loading_problems_are_named(tmp_path):
    with pytest.raises(CalibrationError, match="not found"):
        Camera.load(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("%YAML:1.0\n---\nimage_width: 640\n")
    with pytest.raises(CalibrationError, match="camera_matrix"):
        Camera.load(bad)
    with pytest.raises(CalibrationError, match="3x3"):
        Camera(np.eye(2), [], [0, 0, 0], [0, 0, 0], 10, 10)
