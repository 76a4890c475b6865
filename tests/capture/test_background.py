"""services/capture/background.py on synthetic frames: motion, lighting changes, absorption, ghosts."""
import cv2
import numpy as np
import pytest

from capture.scenes import Person, Room, iou, shirt_boxes
from services.capture.background import PaperBackground
from services.common.config.capture import CaptureParams

FPS = 15.0


def run(det, room, people_at, frames, t0=0.0, gain_at=lambda i: 1.0):
    """Feed frames i in ``frames``; yields (i, motion, labels)."""
    for i in frames:
        img, labels = room.render(people_at(i), gain=gain_at(i))
        yield i, det.apply(img, t0 + i / FPS), labels


def empty(i):
    return []


def test_empty_room_with_sensor_noise_has_no_motion():
    room, det = Room(noise=3.0), PaperBackground(CaptureParams())
    masks = [m.mask.mean() for _, m, _ in run(det, room, empty, range(120))]
    assert max(masks) < 0.001


def test_walking_person_is_covered_and_almost_nothing_else_is():
    room, det = Room(), PaperBackground(CaptureParams())
    walker = lambda i: [Person(x=20 + 2.0 * i, y=215)] if i >= 70 else []  # noqa: E731
    scores = []
    for i, m, labels in run(det, room, walker, range(135)):
        if i >= 72:
            person = labels > 0
            scores.append(iou(m.mask, person))
            far = ~np.pad(person, 6)[6:-6, 6:-6]  # further than the frame difference trail
            far = far & ~np.roll(person, 6, axis=1) & ~np.roll(person, -6, axis=1)
            assert (m.mask & far).sum() < 0.002 * m.mask.size
    assert np.mean(scores) >= 0.8 and min(scores) >= 0.7


def test_person_in_view_at_start_leaves_no_ghost_once_the_background_is_bootstrapped():
    room, det = Room(), PaperBackground(CaptureParams(bootstrap_s=2.0))
    walker = lambda i: [Person(x=40 + 3 * i, y=215)]  # noqa: E731
    ghost_area = Room().render([Person(x=40, y=215)])[1] > 0
    late = [(m.mask & ghost_area).mean() for i, m, _ in run(det, room, walker, range(60)) if i > 2.5 * FPS]
    assert late and max(late) < 0.01


@pytest.mark.parametrize("low, ramp_frames", [(0.25, 1), (0.5, 1), (0.3, 8), (1.8, 1)])
def test_lighting_step_is_recovered_within_two_seconds(low, ramp_frames):
    room, det = Room(), PaperBackground(CaptureParams())
    gain = lambda i: 1.0 if i < 90 else (1.0 + (low - 1.0) * min(1.0, (i - 89) / ramp_frames))  # noqa: E731
    walker = lambda i: [Person(x=20 + 2.0 * i, y=215)] if 60 <= i else []  # noqa: E731
    changed, stray = [], []
    for i, m, labels in run(det, room, walker, range(160), gain_at=gain):
        if i >= 90:
            changed.append(m.mask.mean())
            near = cv2.dilate((labels > 0).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
            stray.append((m.mask & ~near).mean())
            if m.lighting_change:
                assert not m.mask.any()
    # no more than about a quarter of the frame is ever motion (while the background is re-learned
    # the mask is empty and flagged settling), and 2 s after the step only the walker moves
    assert max(changed) < 0.25
    assert max(stray[int(2 * FPS):]) < 0.01
    assert det.lighting_changes >= 1


def test_still_person_is_absorbed_at_the_next_update_as_in_the_paper():
    room, det = Room(), PaperBackground(CaptureParams(beta_s=10.0, bootstrap_s=0.0, ghost_s=0.0))  # the paper's model alone
    sitter = lambda i: [Person(x=60, y=215)] if i >= 15 else []  # noqa: E731
    cover = {i: (m.mask & (labels > 0)).sum() / max(1, (labels > 0).sum()) for i, m, labels in run(det, room, sitter, range(320))}
    assert cover[100] > 0.9  # before the update at t = 10 s: still seen (differs from the background)
    assert cover[199] < 0.15  # after it: mostly background; alpha = 0.2 keeps a fifth of the strongest contrasts
    assert cover[319] < 0.01  # after the second update (t = 20 s): gone


def test_protected_pixels_are_not_absorbed_and_leave_no_ghost():
    room = Room()
    det = PaperBackground(CaptureParams(beta_s=10.0, bootstrap_s=0.0))
    person_px = room.render([Person(x=60, y=215)])[1] > 0
    sitter = lambda i: [Person(x=60, y=215)] if 15 <= i < 200 else []  # noqa: E731
    cover, ghost = [], []
    for i in range(260):
        img, labels = room.render(sitter(i))
        m = det.apply(img, i / FPS, protect=person_px)
        if 160 <= i < 200:
            cover.append((m.mask & person_px).mean() / person_px.mean())
        if i >= 205:
            ghost.append(m.mask.mean())
    assert min(cover) > 0.9  # still motion after the update: protected
    assert max(ghost) < 0.001  # and nothing left behind when they go


def test_person_walking_past_at_update_time_is_not_stamped_into_the_background():
    room = Room()
    det = PaperBackground(CaptureParams(beta_s=5.0, bootstrap_s=0.0))
    walker = lambda i: [Person(x=40 + 4 * (i - 60), y=215)] if 60 <= i < 110 else []  # noqa: E731
    later = [m.mask.mean() for i, m, _ in run(det, room, walker, range(160)) if i >= 115]
    assert det.updates >= 1 and max(later) < 0.003


def test_a_still_blob_is_absorbed_after_ghost_s_unless_protected():
    """Our addition to the paper: a blob where nothing moved for ghost_s heals (the ghost of
    someone who stood where the background was learned); protected pixels (a tracked race) stay."""
    room = Room()
    plain = PaperBackground(CaptureParams(bootstrap_s=0.0, ghost_s=3.0))
    kept = PaperBackground(CaptureParams(bootstrap_s=0.0, ghost_s=3.0))
    person_px = room.render([Person(x=60, y=215)])[1] > 0
    sitter = lambda i: [Person(x=60, y=215)] if i >= 15 else []  # noqa: E731
    cover_plain, cover_kept = {}, {}
    for i in range(15 * 8):
        img, labels = room.render(sitter(i))
        cover_plain[i] = (plain.apply(img, i / FPS).mask & person_px).mean() / person_px.mean()
        cover_kept[i] = (kept.apply(img, i / FPS, protect=person_px).mask & person_px).mean() / person_px.mean()
    assert cover_plain[15 + int(2 * FPS)] > 0.9  # still seen 2 s after sitting down
    assert cover_plain[15 + int(4.5 * FPS)] < 0.05  # absorbed once still for ghost_s
    assert min(cover_kept[i] for i in range(15 + int(4.5 * FPS), 120)) > 0.9


OUTLINE = 2.0  # ghost_edge_ratio: outline ghosts on (the default)


@pytest.mark.parametrize("outline", [0.0, OUTLINE])
def test_someone_who_walks_in_at_the_end_of_the_bootstrap_stands_still_and_leaves(outline):
    """Start-up ghost healing absorbs whatever is still where the just-learned background differed,
    and (outline ghosts off) that can be a person standing there (or, later, the legs of someone
    who fell there); when they go, long after the healing window, the wall and floor they hid
    come back at once: no ghost of theirs until the next beta update (4 min).  With outline
    ghosts on they are not absorbed: their outline is an edge of the frame, not of the
    background; they are seen the whole time they stand, and nothing is left when they go."""
    room = Room()
    det = PaperBackground(CaptureParams(bootstrap_s=2.0, ghost_edge_ratio=outline))
    person_px = room.render([Person(x=80, y=215)])[1] > 0
    # walks in at the end of the bootstrap (so is not in the median), stands still, leaves at 14 s
    at = lambda i: [Person(x=80 - 4 * (28 - i), y=215)] if i < 28 else ([Person(x=80, y=215)] if i < 210 else [])  # noqa: E731
    cover = {}
    for i in range(210 + int(5 * FPS)):
        img, _ = room.render(at(i))
        cover[i] = (det.apply(img, i / FPS).mask & person_px).mean() / person_px.mean()
    if outline:
        assert min(cover[i] for i in range(40, 210)) > 0.9  # seen the whole time they stand
    else:
        assert cover[100] < 0.05  # absorbed: still where the learned background differed
        assert cover[211] > 0.5  # just gone: the absorbed person differs from the frame (a ghost)
    assert max(cover[i] for i in range(210 + int(2.5 * FPS), 210 + int(5 * FPS))) < 0.02  # healed at once, or nothing left
    assert det.updates == 0


@pytest.mark.parametrize("outline", [0.0, OUTLINE])
def test_someone_standing_still_for_most_of_the_bootstrap_shows_once_it_is_learned_with_outline_ghosts(outline):
    """The bootstrap's median takes in whoever stood still for most of its samples (outline
    ghosts off: absorbed, as in the paper).  With outline ghosts on, someone who walked in after
    the first samples and stood still is told from someone who stood there at first and went by
    their outline: the first samples' room is kept behind them, and they show."""
    room = Room()
    det = PaperBackground(CaptureParams(bootstrap_s=2.0, ghost_edge_ratio=outline))
    person_px = room.render([Person(x=150, y=215)])[1] > 0
    # in from the left, still from frame 9 (0.6 s) on: in 6 of the 9 samples
    at = lambda i: [Person(x=150 - 8 * max(0, 9 - i), y=215)] if i >= 2 else []  # noqa: E731
    cover = {}
    for i in range(int(6 * FPS)):
        img, _ = room.render(at(i))
        cover[i] = (det.apply(img, i / FPS).mask & person_px).mean() / person_px.mean()
    seen = min(cover[i] for i in range(int(2.2 * FPS), int(6 * FPS)))
    assert seen > 0.8 if outline else seen < 0.3


def _ghost_left(room: Room, det: PaperBackground, t0: float = 0.0, walked: bool = False) -> tuple[dict[int, float], int]:
    """Someone stands still at x=100 from the first frame through the bootstrap, under a race's person box, and
    walks off at ``leave``: per frame, the share of the place they stood that is motion; and ``leave``."""
    ghost_px = room.render([Person(x=100, y=215)])[1] > 0
    ys, xs = ghost_px.nonzero()
    box = np.zeros_like(ghost_px)
    box[ys.min() - 4:ys.max() + 5, xs.min() - 4:xs.max() + 5] = True  # the race's person box
    leave = int(4 * FPS)
    at = lambda i: [Person(x=100 + 6 * max(0, i - leave), y=215)]  # noqa: E731
    cover = {}
    for i in range(leave + int(4 * FPS)):
        img, _ = room.render(at(i))
        cover[i] = (det.apply(img, t0 + i / FPS, protect=ghost_px, tracked=box, settled=box if walked else None).mask
                    & ghost_px).mean() / ghost_px.mean()
    return cover, leave


# t0: a service's frame times are epoch seconds (1.77e9 in 2026), where a float32 steps by 128 s
@pytest.mark.parametrize("outline, walked, t0", [(0.0, False, 0.0), (OUTLINE, False, 0.0), (OUTLINE, True, 0.0), (OUTLINE, False, 1.77e9)])
def test_the_ghost_of_someone_in_the_learned_background_heals_though_a_race_tracks_it_with_outline_ghosts(outline, walked, t0):
    """Someone stands still from the very first frame through the bootstrap: the background holds
    them.  When they walk off, their ghost is still, and a race found on it protects it from
    the updates and from start-up healing (outline ghosts off: it stays).  With outline ghosts
    on, its outline is an edge of the background, not of the frame: it heals within 2 s all
    the same, and nothing phantom stays; unless the race there has walked (``settled``): then
    it is someone, and stays whatever its outline."""
    det = PaperBackground(CaptureParams(bootstrap_s=2.0, ghost_edge_ratio=outline))
    cover, leave = _ghost_left(Room(), det, t0, walked)
    assert cover[int(3 * FPS)] < 0.05  # in the learned background: not seen while still
    assert cover[leave + 8] > 0.5  # gone: the ghost
    late = max(cover[i] for i in range(leave + int(2 * FPS), leave + int(4 * FPS)))
    assert (late < 0.02) if outline and not walked else (late > 0.5)  # healed, or the ghost stays
    assert det.updates == 0


@pytest.mark.parametrize("noise", [4.5, 6.0])
def test_the_ghost_of_someone_in_the_learned_background_heals_under_a_noisy_camera(noise):
    """As above (outline ghosts on, a race on the ghost that has not walked), with a camera whose
    sensor noise flips scattered pixels of the frame difference every frame: measured as the
    background is learnt, those specks are not motion, so the ghost is still all the same and heals
    within 2 s of the person leaving."""
    det = PaperBackground(CaptureParams(bootstrap_s=2.0, ghost_edge_ratio=OUTLINE))
    cover, leave = _ghost_left(Room(noise=noise), det)
    assert cover[int(3 * FPS)] < 0.05  # in the learned background: not seen while still
    assert cover[leave + 8] > 0.5  # gone: the ghost
    assert max(cover[i] for i in range(leave + int(2 * FPS), leave + int(4 * FPS))) < 0.02  # healed within 2 s
    assert det.specks


def test_a_quiet_camera_keeps_every_pixel_of_the_frame_difference():
    """Noise 2 against the threshold of 25 flips no pixel: nothing is left out of motion there."""
    room, det = Room(noise=2.0), PaperBackground(CaptureParams(bootstrap_s=2.0))
    for i in range(int(3 * FPS)):
        det.apply(room.render([])[0], i / FPS)
    assert det.threshold == 25 and not det.specks


def test_the_speck_rate_follows_the_noise_and_the_threshold():
    from services.capture.background import SPECK_RATE, speck_rate
    assert speck_rate(2.6, 25) < 1e-9 < SPECK_RATE < speck_rate(6.0, 25)
    assert speck_rate(6.0, 40) < speck_rate(6.0, 25) and speck_rate(6.0, 25, colour=False) < speck_rate(6.0, 25)




def test_a_person_absorbed_by_the_papers_update_leaves_no_ghost_when_they_go():
    """Eq. 3 absorbs someone who sits still (as in the paper); when they get up and go, the floor
    and wall that the update overwrote show again and come back at once, not a beta later."""
    room = Room()
    det = PaperBackground(CaptureParams(bootstrap_s=0.0, beta_s=5.0))
    person_px = room.render([Person(x=120, y=215)])[1] > 0
    sits = lambda i: [Person(x=120, y=215)] if 15 <= i < 90 else []  # noqa: E731
    cover = {}
    for i in range(90 + int(3.5 * FPS)):
        img, _ = room.render(sits(i))
        cover[i] = (det.apply(img, i / FPS).mask & person_px).mean() / person_px.mean()
    assert det.updates == 1 and cover[85] < 0.05  # absorbed by the update at 5 s
    assert cover[91] > 0.5  # just gone: the ghost
    assert max(cover[i] for i in range(90 + int(2 * FPS), 90 + int(3.5 * FPS))) < 0.02  # back before the next update


@pytest.mark.parametrize("outline", [0.0, 2.0])
def test_someone_still_while_the_lights_come_back_leaves_no_ghost_when_they_go(outline):
    """The lights go off and on again while someone stays still (asleep, or standing in the dark):
    the re-learnt background holds them.  The background from before the lights went off,
    relit, says what is behind them, so when they go their spot heals within 2 s instead of
    showing their ghost until the next beta update (4 min).  With outline ghosts on, their
    outline (an edge of the frame, not of the relit room) tells that they are there: the relit
    room goes behind them at once and they are seen while they stay."""
    room = Room()
    det = PaperBackground(CaptureParams(bootstrap_s=2.0, ghost_edge_ratio=outline))
    person_px = room.render([Person(x=150, y=215)])[1] > 0
    still = lambda i: [Person(x=150 - 4 * (60 - i), y=215)] if 40 <= i < 60 else ([Person(x=150, y=215)] if 60 <= i < 300 else [])  # noqa: E731
    gain = lambda i: 0.12 if 120 <= i < 200 else 1.0  # noqa: E731
    cover = {}
    for i in range(300 + int(4 * FPS)):
        img, _ = room.render(still(i), gain=gain(i))
        cover[i] = (det.apply(img, i / FPS).mask & person_px).mean() / person_px.mean()
    assert det.lighting_changes >= 2 and det.priors_from_library >= 1
    if outline:
        assert min(cover[i] for i in range(240, 300)) > 0.8  # seen while they stay
        assert cover[301] < 0.02  # and no ghost when they go: the room is behind them
    else:
        assert cover[250] < 0.05  # re-learnt with the still person in it: no motion there
        assert cover[301] > 0.5  # just gone: the re-learnt background differs from the frame (a ghost)
    assert max(cover[i] for i in range(300 + int(2 * FPS), 300 + int(4 * FPS))) < 0.02  # healed
    assert det.updates == 0


def test_a_background_is_relit_by_its_per_channel_gain():
    from services.capture.background import relit

    bg = Room(noise=0.0).render()[0]
    dim = (bg.astype(np.float32) * np.array([0.5, 0.6, 0.7], np.float32)).astype(np.uint8)
    assert np.abs(relit(bg, dim).astype(int) - dim).max() <= 2
    grey = cv2.cvtColor(bg, cv2.COLOR_BGR2GRAY)
    assert np.abs(relit(grey, grey // 2).astype(int) - grey // 2).max() <= 2


def test_a_tracked_persons_silhouette_is_kept_out_of_the_update_but_the_rest_of_their_box_is_not():
    """The person box of a tracked race (from the tracker) keeps what moves inside it out of the
    paper's update, head and trousers included, which no colour model protects; the background
    around the person inside the box is still updated (it follows the light)."""
    room = Room()
    det = PaperBackground(CaptureParams(beta_s=10.0, bootstrap_s=0.0, ghost_s=0.0))
    person_px = room.render([Person(x=60, y=215)])[1] > 0
    ys, xs = np.nonzero(person_px)
    box = np.zeros_like(person_px)
    box[ys.min() - 10:ys.max() + 1, xs.min() - 10:xs.max() + 11] = True
    sitter = lambda i: [Person(x=60, y=215)] if i >= 15 else []
    gain = lambda i: 1.0 if i < 100 else 0.97  # the light drifts a little before the update at 10 s
    cover = {}
    for i in range(200):
        img, _ = room.render(sitter(i), gain=gain(i))
        m = det.apply(img, i / FPS, tracked=box)
        cover[i] = (m.mask & person_px).mean() / person_px.mean()
    assert det.updates >= 1 and min(cover[i] for i in range(160, 200)) > 0.9  # still seen after the update
    around = box & ~cv2.dilate(person_px.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    drifted = room.render([], gain=0.97)[0]
    assert np.abs(det.background[around].astype(int) - drifted[around].astype(int)).mean() < 3.0  # updated around them


def test_with_the_dark_threshold_a_person_in_a_dark_room_is_seen_and_the_dark_room_has_no_motion():
    """dark_level on: in the dark the threshold scales down with the light, to no less than 4
    times the noise.  Off (the default), the person is lost in the dark."""
    dim = lambda i: 0.15  # noqa: E731
    walker = lambda i: [Person(x=60 + 2.0 * i, y=215)] if i >= 45 else []  # noqa: E731
    assert CaptureParams().dark_level == 0.0
    for dark_level, seen in ((60.0, True), (0.0, False)):
        room, det = Room(noise=2.0), PaperBackground(CaptureParams(dark_level=dark_level))
        recall, noise = [], []
        for i, m, labels in run(det, room, walker, range(90), gain_at=dim):
            if 35 <= i < 45:
                noise.append(m.mask.mean())
            if i >= 50:
                recall.append((m.mask & (labels > 0)).sum() / (labels > 0).sum())
        assert max(noise) < 0.001
        assert (np.mean(recall) >= 0.6) if seen else (np.mean(recall) < 0.2), (dark_level, np.mean(recall), det.threshold)


@pytest.mark.parametrize("follow", [0.03, 0.0], ids=["followed", "control-off"])
def test_a_still_person_stays_seen_and_the_room_still_while_the_light_drifts(follow):
    """Light drifting +-18 % over 40 s (clouds, a lamp): with follow_light the frame is scaled back
    to the background's light, so the still person stays whole and the room shows no motion;
    without it (the control) the swing makes most of the frame differ from the background, which
    is then re-learnt with the still person in it: they vanish."""
    room = Room()
    det = PaperBackground(CaptureParams(bootstrap_s=0.0, ghost_s=0.0, follow_light=follow))
    still = Person(x=160, y=215)
    person_px = room.render([still])[1] > 0
    near = cv2.dilate(person_px.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    cover, false = [], []
    for i in range(int(45 * FPS)):
        gain = 1.0 + 0.18 * np.sin(2 * np.pi * max(0.0, i / FPS - 3.0) / 40.0)
        img, _ = room.render([still] if i >= 15 else [], gain=gain)
        m = det.apply(img, i / FPS)
        if i >= 30:
            cover.append((m.mask & person_px).sum() / person_px.sum())
            false.append((m.mask & ~near).mean())
    if follow:
        assert det.lighting_changes == 0 and det.light_followed > 0
        assert min(cover) > 0.9 and max(false) < 0.005, (min(cover), max(false))
    else:  # the swing re-learns the background (more than half the frame differs), the person in it
        assert det.lighting_changes > 0 and min(cover) < 0.1, (det.lighting_changes, min(cover))


@pytest.mark.parametrize("case", ["healed", "off", "she is there"])
def test_the_ghost_of_someone_who_sat_through_start_up_heals_by_their_colours_under_a_race(case):
    """She sits still from the first frame through the bootstrap (the background holds her), then
    gets up and walks off; a race born on her ghost protects it, and with outline ghosts off
    nothing else heals it.  Her walked race's colours are in the background there and neither in
    the frame nor in the room around it: it is her ghost, healed within 2 s and reported
    (``Motion.ghosts``, for the tracker to end the race on it).  Not with colour ghosts off; and
    not while she is there herself (her person box over it: a still part of her before something
    of her colour)."""
    room = Room()
    her = Person(x=100, y=215)
    det = PaperBackground(CaptureParams(bootstrap_s=2.0, ghost_edge_ratio=0.0,
                                        colour_ghost_ratio=0.0 if case == "off" else 3.0))
    ghost_px = room.render([her])[1] > 0
    ys, xs = ghost_px.nonzero()
    box = np.zeros_like(ghost_px)
    box[ys.min() - 4:ys.max() + 5, xs.min() - 4:xs.max() + 5] = True  # the race on the ghost: its person box
    leave = int(4 * FPS)
    at = lambda i: Person(x=100 + 6 * max(0, i - leave), y=215)  # noqa: E731
    cover, reported = {}, []
    for i in range(leave + int(4 * FPS)):
        img, labels = room.render([at(i)])
        where = box if case == "she is there" else cv2.dilate((labels > 0).view(np.uint8), np.ones((9, 9), np.uint8)).view(bool)
        m = det.apply(img, i / FPS, protect=ghost_px, tracked=box, colours=[(shirt_boxes(her), where)])
        cover[i] = (m.mask & ghost_px & (labels == 0)).mean() / ghost_px.mean()
        reported += [(i, b) for b in m.ghosts or []]
    assert cover[leave + 8] > 0.3  # she went: her ghost shows
    late = max(cover[i] for i in range(leave + int(2 * FPS), leave + int(4 * FPS)))
    if case == "healed":
        assert late < 0.02, late
        x0, y0, x1, y1 = xs.min(), ys.min(), xs.max() + 1, ys.max() + 1
        assert any(b[0] <= x1 and b[2] >= x0 and b[1] <= y1 and b[3] >= y0 and leave < i <= leave + 2 * FPS for i, b in reported), reported
    else:
        assert late > 0.3, late
        assert not reported


def test_a_still_person_beside_a_piece_of_them_healed_as_a_ghost_is_not_its_rest():
    """Someone in the start-up background steps 0.3 m aside and stands still before a striped wall, in
    clothes close to its colours; the outline test wrongly heals a piece of them (about a tenth).  The rest
    of a ghost is no larger than what healed beside it: the person (ten times that) is not taken for
    the rest of it, and stays as much seen as with rests off."""
    def cover(rest_s):
        room = Room()
        for x in range(0, 320, 8):
            room.background[:200, x:x + 4] *= 0.75
        det = PaperBackground(CaptureParams(bootstrap_s=2.0, ghost_rest_s=rest_s))
        leave = int(4 * FPS)
        at = lambda i: [Person(x=100 + 37 * min(max(0, i - leave), 12) / 12, y=215, shirt=(150, 165, 175), trousers=(135, 150, 160))]  # noqa: E731
        person = room.render(at(leave + 12))[1] > 0
        seen = []
        for i in range(leave + int(8 * FPS)):
            img, lab = room.render(at(i))
            ys, xs = (lab > 0).nonzero()
            box = np.zeros_like(person)
            box[ys.min() - 4:ys.max() + 5, xs.min() - 4:xs.max() + 5] = True
            m = det.apply(img, 1.77e9 + i / FPS, tracked=box)
            seen.append((m.mask & person).mean() / person.mean())
        return min(seen[-int(4 * FPS):])
    assert cover(3.0) >= cover(0.0) - 0.02 and cover(3.0) > 0.5
