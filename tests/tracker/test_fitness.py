import numpy as np
import pytest

from services.common.camera import Camera
from services.tracker.explorers import Explorers, ray_box
from services.tracker.fitness import CameraRig, FitnessModel, combine


def rig(dist=None):
    cams = {
        "a": Camera.look_at([0.1, 0.1, 2.4], [2.5, 2.0, 0.8], 320, 240, hfov_deg=85, dist=dist),
        "b": Camera.look_at([4.9, 3.9, 2.4], [2.5, 2.0, 0.8], 320, 240, hfov_deg=85, dist=dist),
    }
    return CameraRig(cams)


def brute_force_count(mask: np.ndarray, u: int, v: int, n: int) -> int:
    h = n // 2
    return int(mask[max(0, v - h):v + h + 1, max(0, u - h):u + h + 1].sum())


@pytest.mark.parametrize("n", [1, 3, 5, 7])
def test_box_counts_from_integral_images_equal_direct_counts(n):
    r = rig()
    rng = np.random.default_rng(0)
    masks = [rng.random((240, 320)) > 0.7 for _ in r.ids]
    fm = FitnessModel(r, n, drop_worst=False)
    fm.set_masks(masks, {})
    pts = rng.uniform([0, 0, 0], [5, 4, 2.5], (400, 3))
    s = fm.evaluate(pts)
    for c in range(2):
        for i in np.flatnonzero(s.seen[c])[:100]:
            u, v = s.u[c, i], s.v[c, i]
            k = brute_force_count(masks[c], u, v, n)
            assert s.p_mov[c, i] == pytest.approx(max(1, k) / (n * n))  # eq. 2


def test_projection_into_ideal_images_agrees_with_the_camera_model():
    r = rig()
    pts = np.random.default_rng(1).uniform([0.5, 0.5, 0], [4.5, 3.5, 2], (200, 3))
    u, v, inside = r.project(pts)
    for c, cam in enumerate(r.cameras):
        ref = np.rint(cam.project(pts).uv)
        assert np.array_equal(np.stack([u[c], v[c]], 1)[inside[c]], ref[inside[c]])


def test_distorted_cameras_read_undistorted_masks():
    """A mask drawn in the real (distorted) image is found by projecting the 3D point."""
    r = rig(dist=[-0.2, 0.05, 0, 0, 0])
    point = np.array([[3.0, 1.5, 1.0]])
    masks = []
    for cam in r.cameras:
        m = np.zeros((240, 320), bool)
        u, v = np.rint(cam.project(point).uv[0]).astype(int)
        m[v - 3:v + 4, u - 3:u + 4] = True
        masks.append(m)
    fm = FitnessModel(r, 5)
    fm.set_masks(masks, {})
    s = fm.evaluate(point)
    assert fm.explorer_fitness(s, slice(None))[0] == pytest.approx(1.0)


def test_colour_votes_only_where_a_race_has_a_mask_and_fitness_is_eq_4():
    r = rig()
    motion = [np.zeros((240, 320), bool), np.ones((240, 320), bool)]
    colour = {7: [np.ones((240, 320), bool), None]}  # camera b has no colour mask (greyscale)
    fm = FitnessModel(r, 5, drop_worst=False)
    fm.set_masks(motion, colour)
    p = np.array([[2.5, 2.0, 1.0]])
    s = fm.evaluate(np.repeat(p, 2, 0), np.array([7, 3]))
    fit = fm.race_fitness(s, slice(None))
    # race 7: camera a (no motion, full colour) 0.5 * (1/25 + 1), camera b motion only: 1
    assert fit[0] == pytest.approx((0.5 * (1 / 25 + 1) + 1.0) / 2)
    # race 3 has no colour model: motion only
    assert fit[1] == pytest.approx((1 / 25 + 1.0) / 2)


def test_explorers_ahead_of_the_races_get_motion_only_and_races_the_same_support():
    """Evaluating explorers and races in one batch (colour from the first race individual on)
    gives the races exactly the support they get evaluated alone."""
    r = rig()
    rng = np.random.default_rng(3)
    motion = [rng.random((240, 320)) > 0.6 for _ in r.ids]
    colour = {7: [rng.random((240, 320)) > 0.5, None]}
    fm = FitnessModel(r, 5, drop_worst=False)
    fm.set_masks(motion, colour)
    explorers = rng.uniform([0, 0, 0], [5, 4, 2.5], (30, 3))
    members = rng.uniform([1, 1, 0], [4, 3, 2], (20, 3))
    race = np.repeat([7, 3], 10)
    both = fm.evaluate(np.concatenate([explorers, members]), race, colour_from=30)
    alone = fm.evaluate(members, race)
    assert np.array_equal(fm.race_support(both, slice(30, None)), fm.race_support(alone, slice(None)))
    assert np.array_equal(both.p_mov[:, :30], fm.evaluate(explorers).p_mov)
    assert both.p_col.shape == (2, 20)
    with pytest.raises(ValueError, match="colour starts at 30"):
        fm.race_support(both, slice(0, None))


def test_combine_averages_seeing_cameras_and_drops_the_worst_of_four():
    values = np.array([[1.0, 1.0], [1.0, 0.5], [1.0, 0.04], [0.04, 1.0]])
    seen = np.array([[True, True], [True, True], [True, False], [True, True]])
    assert combine(values, seen, False).tolist() == pytest.approx([(3.04) / 4, 2.5 / 3])
    # first point: four cameras see it, the worst (0.04) is left out; second: only three see it
    assert combine(values, seen, True).tolist() == pytest.approx([1.0, 2.5 / 3])


def test_a_point_no_camera_sees_has_no_fitness():
    r = rig()
    fm = FitnessModel(r, 5)
    fm.set_masks([np.ones((240, 320), bool)] * 2, {})
    s = fm.evaluate(np.array([[2.5, 2.0, 60.0]]))  # straight above both cameras
    assert fm.explorer_fitness(s, slice(None))[0] == 0.0


def test_abduction_places_explorers_on_rays_of_motion_pixels_inside_the_room():
    r = rig()
    lo, hi = np.zeros(3), np.array([5.0, 4.0, 2.6])
    ex = Explorers(r.cameras, lo, hi, 400, abduction_fraction=1.0)
    mask = np.zeros((240, 320), bool)
    mask[100:120, 150:160] = True
    ex.set_motion([mask, None], np.random.default_rng(0))
    pts = ex.generate(np.random.default_rng(1))
    assert pts.shape == (400, 3)
    assert np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9)
    uv = np.rint(r.cameras[0].project(pts).uv).astype(int)
    assert mask[uv[:, 1].clip(0, 239), uv[:, 0].clip(0, 319)].mean() > 0.95
    depth = np.linalg.norm(pts - r.cameras[0].center, axis=1)
    assert depth.std() > 0.5  # spread along the rays, not bunched at one depth


def test_without_motion_explorers_are_uniform_random_mutations():
    r = rig()
    lo, hi = np.zeros(3), np.array([5.0, 4.0, 2.6])
    ex = Explorers(r.cameras, lo, hi, 4000, abduction_fraction=0.5)
    ex.set_motion([None, None], np.random.default_rng(0))
    pts = ex.generate(np.random.default_rng(1))
    np.testing.assert_allclose(pts.mean(axis=0), (lo + hi) / 2, atol=0.1)


def test_ray_box_intersection():
    t0, t1 = ray_box(np.array([-1.0, 0.5, 0.5]), np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.zeros(3), np.ones(3))
    assert t0[0] == pytest.approx(1.0) and t1[0] == pytest.approx(2.0)
    assert t1[1] < t0[1]  # misses
