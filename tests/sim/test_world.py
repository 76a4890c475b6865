import numpy as np
import pytest

from services.sim.scenario import library
from services.sim.world import Simulation

from conftest import living_room
from services.sim.scenario import scenario_from_dict


@pytest.fixture(scope="module")
def walk():
    return Simulation("walk", seed=0)


@pytest.mark.parametrize("name", library())
def test_every_library_scenario_renders_every_camera(name):
    sim = Simulation(name)
    n = sim.frame_count()
    assert n == round(sim.scenario.duration_s * 15)
    for cid in sim.camera_ids:
        for i in (0, n // 2):
            r = sim.render(cid, i)
            cam = sim.camera(cid)
            assert r.image.shape == (cam.height, cam.width, 3) and r.image.dtype == np.uint8
            assert r.labels.shape == (cam.height, cam.width) and r.labels.dtype == np.int16
            assert r.depth.dtype == np.float32
            if not r.failed:
                assert r.image.std() > 3  # a textured room, not a flat frame
    truth = sim.truth(n // 2)
    assert [p.id for p in truth.people] == [p.id for p in sim.scenario.people]


def test_projected_truth_lands_on_the_persons_silhouette(walk):
    checked = 0
    for i in range(0, walk.frame_count(), 7):
        truth = walk.truth(i)
        p = truth.people[0]
        for cid in walk.camera_ids:
            if p.visible[cid] < 0.95:
                continue
            r = walk.render(cid, i)
            cam = walk.camera(cid)
            for point in (p.torso, p.head):
                u, v = np.round(cam.project(point[None]).uv[0]).astype(int)
                assert r.labels[v, u] == 1, (i, cid, point)
            checked += 1
    assert checked > 100


def test_silhouette_lies_inside_the_projected_body_and_covers_it(walk):
    for i in (0, 40, 120, 200):
        a, b, radii = walk.body(0, i)
        for cid in walk.camera_ids:
            cam = walk.camera(cid)
            mask = walk.render(cid, i).labels == 1
            if not mask.any():
                continue
            vs, us = np.nonzero(mask)
            # every capsule axis point that is in view projects inside the silhouette's bounding box
            axis = np.vstack([a, b])
            proj = cam.project(axis)
            uv = proj.uv[proj.in_image]
            assert (uv[:, 0] >= us.min() - 1).all() and (uv[:, 0] <= us.max() + 1).all()
            assert (uv[:, 1] >= vs.min() - 1).all() and (uv[:, 1] <= vs.max() + 1).all()
            # and the silhouette does not stick out of the projected body (grown by the radii)
            surface = np.vstack([axis + dz for dz in ([0, 0, 0.15], [0, 0, -0.15], [0.15, 0, 0], [-0.15, 0, 0], [0, 0.15, 0], [0, -0.15, 0])])
            su = cam.project(surface).uv
            assert us.min() >= su[:, 0].min() - 1 and us.max() <= su[:, 0].max() + 1
            assert vs.min() >= su[:, 1].min() - 1 and vs.max() <= su[:, 1].max() + 1


def test_same_seed_gives_identical_frames_and_another_seed_other_noise():
    a, b, c = Simulation("cross-2", seed=3), Simulation("cross-2", seed=3), Simulation("cross-2", seed=4)
    for i in (50, 10, 50):  # out of order: frames do not depend on what was rendered before
        assert np.array_equal(a.render("cam2", i).image, b.render("cam2", i).image)
    assert not np.array_equal(a.render("cam2", 10).image, c.render("cam2", 10).image)
    assert np.array_equal(a.render("cam2", 10).labels, c.render("cam2", 10).labels)
    assert not np.array_equal(a.render("cam2", 10).image, a.render("cam2", 11).image)


def test_noise_has_the_configured_strength():
    s = scenario_from_dict(living_room(cameras=[{"id": "c", "position": [0.1, 0.1, 2.4], "look_at": [3, 2, 0.8], "noise": 4.0}]))
    sim = Simulation(s)
    diff = sim.render("c", 1).image.astype(float) - sim.render("c", 2).image.astype(float)
    assert np.std(diff) == pytest.approx(4.0 * np.sqrt(2), rel=0.1)


def _one_camera(person_at, furniture=(), extra_people=()):
    people = [{"id": "p", "shirt": "red", "start": {"at": person_at, "heading": 180}}]
    people += [{"id": f"q{i}", "shirt": "green", "start": {"at": xy}} for i, xy in enumerate(extra_people)]
    return Simulation(scenario_from_dict(living_room(
        cameras=[{"id": "c", "position": [0.2, 2.0, 1.5], "look_at": [5.0, 2.0, 1.0], "hfov": 90}],
        room={"size": [6.0, 4.0, 2.7], "furniture": list(furniture)}, people=people)))


def test_furniture_hides_a_person_behind_it():
    wardrobe = {"id": "w", "kind": "wardrobe", "min": [3.0, 1.2, 0], "max": [3.5, 2.8, 2.3]}
    hidden = _one_camera([4.8, 2.0], [wardrobe])
    assert hidden.truth(0).people[0].visible["c"] == 0.0
    assert not (hidden.render("c", 0).labels == 1).any()
    in_front = _one_camera([2.4, 2.0], [wardrobe])
    assert in_front.truth(0).people[0].visible["c"] > 0.95


def test_a_sofa_hides_the_legs_of_a_person_standing_behind_it():
    sofa = {"id": "s", "kind": "sofa", "min": [2.4, 1.0, 0], "max": [3.2, 3.0, 0.9]}
    sim = _one_camera([3.8, 2.0], [sofa])
    truth = sim.truth(0).people[0]
    assert 0.2 < truth.visible["c"] < 0.9
    r = sim.render("c", 0)
    u, v = np.round(sim.camera("c").project(truth.head[None]).uv[0]).astype(int)
    assert r.labels[v, u] == 1
    knee = np.array([3.8, 2.0, 0.3])
    u, v = np.round(sim.camera("c").project(knee[None]).uv[0]).astype(int)
    assert r.labels[v, u] == 0 and r.depth[v, u] < sim.camera("c").project(knee[None]).depth[0]


def test_the_nearer_person_hides_the_farther_one():
    sim = _one_camera([4.5, 2.0], extra_people=[[2.5, 2.0]])
    far, near = sim.truth(0).people
    assert near.visible["c"] > 0.95 and far.visible["c"] < 0.6
    assert (sim.render("c", 0).labels == 2).sum() > (sim.render("c", 0).labels == 1).sum()


def test_standing_and_lying_heights_match_the_body_model():
    sim = Simulation("fall-forward")
    standing = sim.truth(0).people[0]
    assert standing.torso[2] == pytest.approx(0.7 * 1.68, abs=0.08) and standing.posture == "walking"
    assert standing.head[2] == pytest.approx(1.68 - 0.063 * 1.68, abs=0.05)
    events = {e.kind: e.t for e in sim.events()}
    assert 5.0 <= events["fall_start"] <= 8.0
    assert events["reached_floor"] - events["fall_start"] == pytest.approx(0.9)
    down = sim.truth(int((events["reached_floor"] + 1) * sim.fps)).people[0]
    assert 0.1 <= down.torso[2] <= 0.2 and down.on_floor and down.posture == "on_floor"
    assert down.centroid[2] < 0.2
    falling = sim.truth(int((events["fall_start"] + 0.45) * sim.fps)).people[0]
    assert falling.posture == "falling" and not falling.on_floor


@pytest.mark.parametrize("name, posture", [("lie-bed", "lying"), ("lie-sofa", "lying"), ("crouch-pickup", "crouching"), ("sit-sofa-5min", "sitting")])
def test_resting_postures_are_never_on_the_floor(name, posture):
    sim = Simulation(name)
    frames = range(0, sim.frame_count(), 15)
    truths = [sim._pose_cache(i)[0] for i in frames]
    assert not any(t.on_floor for t in truths)
    assert any(t.posture == posture for t in truths)
    assert not any(e.kind == "fall_start" for e in sim.events())


def test_fall_and_get_up_events_are_in_order():
    sim = Simulation("fall-getup")
    kinds = [e.kind for e in sim.events()]
    assert kinds == ["fall_start", "reached_floor", "got_up"]
    ev = {e.kind: e.t for e in sim.events()}
    assert ev["got_up"] - ev["reached_floor"] < 30
    after = sim._pose_cache(int((ev["got_up"] + 0.5) * sim.fps))[0]
    assert not after.on_floor and after.torso[2] > 1.0


def test_people_enter_and_leave_through_the_door():
    sim = Simulation("leave-room")
    (left,) = [e for e in sim.events() if e.kind == "left"]
    before, after = sim.truth(int((left.t - 1) * sim.fps)).people[0], sim.truth(int((left.t + 2) * sim.fps)).people[0]
    assert before.in_room and not after.in_room and after.posture == "absent"
    assert all(v == 0 for v in after.visible.values())
    cross = Simulation("cross-3")
    entered = [e for e in cross.events() if e.kind == "entered"]
    assert [e.person for e in entered] == ["carla"]
    assert cross.truth(0).people[2].posture == "absent"
    assert cross.truth(int((entered[0].t + 1) * cross.fps)).people[2].in_room


def test_lights_off_darken_the_image_and_on_restores_it():
    sim = Simulation("lights-off-on")
    on, off, back = (sim.render("cam1", int(t * sim.fps)).image.mean() for t in (5, 15, 25))
    assert off < 0.2 * on and back == pytest.approx(on, rel=0.1)


def test_greyscale_cameras_give_equal_channels_and_ir_ignores_room_light():
    sim = Simulation("night-ir")
    ir, colour = sim.render("cam1", 30).image, sim.render("cam2", 30).image
    assert np.array_equal(ir[..., 0], ir[..., 1]) and np.array_equal(ir[..., 1], ir[..., 2])
    assert not np.array_equal(colour[..., 0], colour[..., 2])
    assert ir.mean() > 2 * colour.mean()


def test_a_failed_camera_gives_black_frames_and_no_visibility():
    sim = Simulation("camera-failure")
    assert sim.camera_failed("cam2", 10.0) and not sim.camera_failed("cam2", 7.9) and not sim.camera_failed("cam1", 10.0)
    r = sim.render("cam2", 150)
    assert r.failed and not r.image.any()
    truth = sim.truth(150)
    assert truth.failed == ["cam2"] and truth.people[0].visible["cam2"] == 0.0 and truth.people[0].visible["cam1"] > 0


def test_fall_behind_the_sofa_is_half_hidden():
    sim = Simulation("fall-behind-sofa")
    ev = {e.kind: e.t for e in sim.events()}
    p = sim.truth(int((ev["reached_floor"] + 2) * sim.fps)).people[0]
    assert p.on_floor
    assert max(p.visible["cam1"], p.visible["cam2"]) < 0.35
    assert max(p.visible["cam3"], p.visible["cam4"]) > 0.6


def test_jpeg_artefacts_change_the_image_but_not_its_content():
    doc = living_room(cameras=[{"id": "c", "position": [0.1, 0.1, 2.4], "look_at": [3, 2, 0.8], "noise": 0}],
                      people=[{"id": "p", "start": {"at": [3, 2]}}])
    plain = Simulation(scenario_from_dict(doc)).render("c", 0).image
    doc["cameras"][0]["jpeg_quality"] = 30
    jpeg = Simulation(scenario_from_dict(doc)).render("c", 0).image
    diff = np.abs(plain.astype(int) - jpeg.astype(int))
    assert diff.max() > 10 and diff.mean() < 6


def test_capsule_image_boxes_never_clip_a_silhouette(monkeypatch):
    import services.sim.raster as raster

    sim = Simulation("cross-2")
    tight = [sim.render(c, i).labels for c in sim.camera_ids for i in (0, 60, 120)]

    def whole_image(cam, a, b, r, margin=2):
        return np.tile([0, 0, cam.width, cam.height], (len(a), 1))

    monkeypatch.setattr(raster, "image_boxes", whole_image)
    full = Simulation("cross-2")
    loose = [full.render(c, i).labels for c in full.camera_ids for i in (0, 60, 120)]
    for x, y in zip(tight, loose):
        assert np.array_equal(x, y)
