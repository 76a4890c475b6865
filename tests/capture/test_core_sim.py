"""The capture core on simulator frames (services/sim): the must-show results of issue 4.

- walking: the motion mask covers the rendered silhouette (IoU >= 0.7) and almost nothing else;
- sitting still on the sofa for 5 minutes: absorbed into the background at the paper's
  beta = 4 min update, still covered by the colour mask of their race;
- lights off and on: the frame is motion-free again within 2 s.
"""
import numpy as np
import pytest

from capture.scenes import iou
from services.capture.core import CaptureCore
from services.common.colour import boxes_from_hist
from services.common.config.capture import CaptureParams
from services.common.schema import ColourModel

world = pytest.importorskip("services.sim.world")
scenario = pytest.importorskip("services.sim.scenario")


def simulation(name: str):
    return world.Simulation(scenario.load_scenario(name), seed=0)


def far_from(labels: np.ndarray, px: int = 6) -> np.ndarray:
    """Pixels further than ``px`` from any person (the frame-difference trail stays within that)."""
    import cv2
    near = cv2.dilate((labels > 0).astype(np.uint8), np.ones((2 * px + 1, 2 * px + 1), np.uint8))
    return near == 0


@pytest.mark.parametrize("camera", ["cam1", "cam2"])
def test_motion_mask_covers_the_walking_person_and_almost_nothing_else(camera):
    sim = simulation("walk")
    core = CaptureCore(CaptureParams(), camera)
    scores, stray = [], []
    for i in range(int(12 * sim.fps)):
        r = sim.render(camera, i)
        mf = core.process(r.image, i / sim.fps, i)
        person = r.labels > 0
        if i / sim.fps > 5.0 and person.sum() > 200:  # after the 4 s bootstrap, person in view
            scores.append(iou(mf.motion, person))
            stray.append((mf.motion & far_from(r.labels)).mean())
    assert len(scores) > 60
    print(f"{camera}: IoU mean {np.mean(scores):.3f}, 10th percentile {np.percentile(scores, 10):.3f}, stray {max(stray):.4f}")
    assert np.mean(scores) >= 0.7 and np.percentile(scores, 10) >= 0.6
    assert max(stray) < 0.005  # almost nothing else: under 0.5 % of the frame away from the person


def _sit_still_for_five_minutes(variants: dict[str, CaptureParams], camera: str = "cam1"):
    """Run sit-sofa-5min: full rate while walking, 1 frame/s while sitting (the background model
    still updates at beta = 4 min of scenario time).  The race's colour is learnt the way the
    tracker learns it: boxes_from_hist over the cell histograms of the motion pixels in the first
    seconds; its ROI is the person's bounding box (standing in for the tracker's projections).
    One core per variant, all fed the same frames."""
    sim = simulation("sit-sofa-5min")
    cores = {name: CaptureCore(p, camera) for name, p in variants.items()}
    learnt = np.zeros(32)
    model = None
    out = {name: [] for name in variants}
    fps = sim.fps
    frames = list(range(0, int(8 * fps))) + list(range(int(8 * fps), int(300 * fps), int(fps)))
    for i in frames:
        r = sim.render(camera, i)
        person = r.labels > 0
        ys, xs = np.nonzero(person)
        if model is not None and len(xs):
            model.roi[camera] = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
        for name, core in cores.items():
            mf = core.process(r.image, i / fps, i, [model] if model else None)
            if model is None and name == "paper":
                learnt += mf.cell_hist.reshape(-1, 32).sum(axis=0)
            if person.sum() and model is not None:
                colour = mf.colour.get(1, np.zeros_like(person))
                out[name].append((i / fps, (mf.motion & person).mean() / person.mean(), (colour & person).mean() / person.mean(),
                                  colour[far_from(r.labels, 40)].mean()))
        if model is None and i == int(3 * fps):
            model = ColourModel(race=1, boxes=boxes_from_hist(learnt))
    return {name: np.array(rows) for name, rows in out.items()}, cores


def test_person_sitting_still_for_five_minutes_stays_covered_by_their_race_colour_mask():
    # "paper": the paper's background model alone (our defaults protect tracked races and heal ghosts)
    res, cores = _sit_still_for_five_minutes({"paper": CaptureParams(protect_tracked=False, ghost_s=0.0),
                                               "protected": CaptureParams(protect_tracked=True, ghost_s=0.0)})
    t, motion, colour, stray = res["paper"].T
    seated = (t > 20) & (t < 240)
    after = t > 250  # after the paper's background update at 4 min
    assert cores["paper"].motion.updates >= 1
    print(f"motion cover seated {motion[seated].mean():.2f} -> after the update {motion[after].mean():.2f}; "
          f"colour cover seated {colour[seated].mean():.2f} -> after {colour[after].mean():.2f}")
    assert motion[after].mean() < 0.25  # absorbed into the background, as the paper says
    assert colour[after].min() >= 0.3  # the colour mask of the race keeps seeing them
    assert colour[after].mean() >= 0.8 * colour[seated].mean()
    assert stray.max() < 0.001  # and (next to) nothing far from them: the mask stays inside the widened ROI

    # protect_tracked: the race-coloured part of the body is kept out of the update, not absorbed
    t, motion_p, _, _ = res["protected"].T
    print(f"protect_tracked: motion cover after the update {motion_p[after].mean():.2f}")
    assert motion_p[after].mean() > 0.3


def test_lights_off_and_on_are_recovered_within_two_seconds():
    sim = simulation("lights-off-on")
    core = CaptureCore(CaptureParams(), "cam1")
    rows = []
    for i in range(int(30 * sim.fps)):
        r = sim.render("cam1", i)
        mf = core.process(r.image, i / sim.fps, i)
        stray = (mf.motion & far_from(r.labels)).mean()
        rows.append((i / sim.fps, stray, mf.lighting_change))
    t, stray, changes = np.array(rows).T
    assert changes[(t > 9.5) & (t < 11)].any() and changes[(t > 19.5) & (t < 21)].any()
    for switch in (10.0, 20.0):
        late = (t >= switch + 2.0) & (t < switch + 8.0)
        print(f"switch at {switch:g} s: stray motion max {stray[(t >= switch) & (t < switch + 2)].max():.3f} in the first 2 s, "
              f"{stray[late].max():.4f} after")
        assert stray[late].max() < 0.01
    assert stray.max() < 0.5  # never the whole frame


def test_infrared_camera_gives_motion_only_and_colour_camera_colour_too():
    sim = simulation("night-ir")
    everywhere = lambda camera: [ColourModel(1, [(0, 179, 0, 255, 0, 255)], {camera: (0, 0, 320, 240)})]  # noqa: E731
    for camera, grey in (("cam1", True), ("cam2", False)):
        core = CaptureCore(CaptureParams(), camera)
        cover = []
        for i in range(int(8 * sim.fps)):
            r = sim.render(camera, i)
            mf = core.process(r.image, i / sim.fps, i, everywhere(camera))
            person = r.labels > 0
            if i / sim.fps > 1 and person.any():
                cover.append((mf.motion & person).sum() / person.sum())
        assert mf.greyscale == grey
        assert (mf.colour == {}) == grey and (mf.race_hist == {}) == grey
        if grey:  # the infrared camera still sees the person move
            assert not mf.cell_hist.any() and np.mean(cover) > 0.3


def test_a_wall_clock_stepped_back_mid_learning_does_not_stall_the_background():
    """NTP steps the wall clock back 10 min (a box that booted with its clock ahead) while the background
    is learnt: the masks carry the wall time, the background model runs on the steady clock and learns in
    bootstrap_s as on any start (on the wall clock it waited the 10 min, its masks empty), and the walker is seen."""
    step_s = -600.0
    sim = simulation("walk")
    core = CaptureCore(CaptureParams(), "cam1")
    settling, seen = [], []
    for i in range(int(6 * sim.fps)):
        steady = i / sim.fps
        wall = 1.77e9 + steady + (step_s if i >= 10 else 0.0)
        r = sim.render("cam1", i)
        mf = core.process(r.image, wall, i, steady=steady)
        assert mf.t == wall
        settling.append(mf.settling)
        if steady >= 3.0:
            seen.append(iou(mf.motion, r.labels > 0))
    learnt = settling.index(False, 1)  # the first frame starts the background; the next ones learn it
    assert 0 < learnt <= int(2.5 * sim.fps) and not any(settling[learnt:])
    assert np.mean(seen) >= 0.6


@pytest.mark.parametrize("every_s, unlearnt", [(1.0, True), (4.0, True), (15.0, False)])
def test_a_light_that_changes_every_few_seconds_leaves_the_background_learning(every_s, unlearnt):
    """A television's cuts, a tube that flickers in bursts: each jump of the light re-learns the background
    (2 s, masks empty).  Changes every 4 s leave it learnt half the time, never for learn_steady_s: it counts
    as learning all along (over learn_max_s: the camera goes offline); every 15 s it is learnt between them."""
    from capture.scenes import Room

    room, core = Room(), CaptureCore(CaptureParams(bootstrap_s=2.0), "cam1")
    longest = 0.0
    fps = 15.0
    for i in range(int(60 * fps)):
        t = i / fps
        img, _ = room.render([], gain=1.0 if int(t / every_s) % 2 == 0 else 0.5)
        core.update(img, t)
        longest = max(longest, core.learning_for(t))
    assert (longest > core.params.learn_max_s) == unlearnt, longest


def test_time_without_frames_is_neither_learning_nor_learnt():
    """A camera that drops out while its background is being learnt (a light flickering, then the stream
    lost for a minute: its watchdog reports it stalled) has not been learning all that time: back, it has
    learnt for as long as it had before; and a source that delivers its flickering room in bursts between
    outages longer than learn_steady_s is still a room it cannot learn."""
    from capture.scenes import Room

    fps = 15.0

    def run(bursts):
        room, core = Room(), CaptureCore(CaptureParams(bootstrap_s=2.0), "cam1")
        longest, t0 = 0.0, 0.0
        for length, gap in bursts:
            for i in range(int(length * fps)):  # the light jumps every second: learning all along
                t = t0 + i / fps
                img, _ = room.render([], gain=1.0 if int(t) % 2 == 0 else 0.5)
                core.update(img, t)
                longest = max(longest, core.learning_for(t))
            t0 = t + gap
        return core, longest

    for away in (60.0, 7.0):  # a minute away; 7 s (over stall_timeout_s: the watchdog said it stalled)
        core, longest = run([(20.0, away), (1.0, 0.0)])
        assert 20.0 < longest < 22.0, (away, longest)  # 20 s of learning, then away, then 1 s: 21 s, not 81 or 28
    core, longest = run([(25.0, 11.0)] * 4)
    assert longest > core.params.learn_max_s, longest
