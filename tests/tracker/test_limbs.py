"""Who becomes a track (TrackerCore._timers, _joined): a race on part of a tracked person out of
their race's reach (legs stretched out, a body getting up off a sofa) is joined to them through
the visual hull and is not published; someone else as far away stands apart, some view sees the
gap, and their race is.  Only beside a race that walked (one that has not may be on a ghost)."""
import numpy as np
import pytest

from services.common.schema import HIST_LEN, MaskFrame
from services.replay.pipeline import RoomPipeline
from services.replay.simsite import site_for_simulation
from services.sim.world import Simulation


def _tracker(**params):
    sim = Simulation("walk", seed=0)
    site = site_for_simulation(sim, tracker=params or None)
    return RoomPipeline(site, site.rooms[0].id, seed=0, alarms=False).tracker


def _masks(tracker, boxes):
    """Every camera's motion mask of the solid boxes (lo, hi) in the room: their silhouettes."""
    out = {}
    for c, cid in enumerate(tracker.rig.ids):
        w, h = (int(v) for v in tracker.rig.size[c])
        motion = np.zeros((h, w), bool)
        for lo, hi in boxes:
            axes = [np.arange(a, b + 1e-9, 0.02) for a, b in zip(lo, hi)]
            pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
            u, v = np.rint(tracker.rig.project_image(c, pts)).astype(int).T
            ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
            motion[v[ok], u[ok]] = True
        out[cid] = MaskFrame(cid, 0.0, 1, motion, np.zeros((6, 8, HIST_LEN), np.uint16))
    return out


SITTER = ((1.8, 1.8, 0.0), (2.2, 2.2, 1.3))  # someone sitting (a column from the floor to their head)
LEGS = ((2.2, 1.9, 0.05), (3.1, 2.1, 0.5))  # ... their legs stretched out along x, to 1.1 m from their middle
OTHER = ((2.95, 1.8, 0.0), (3.3, 2.2, 1.7))  # someone else standing 1.1 m from them: a gap of 0.75 m


@pytest.mark.parametrize("case", ["legs", "someone else", "legs, check off", "legs of a race that has not walked"])
def test_a_race_on_a_limb_joined_to_a_tracked_person_is_not_published_and_one_on_someone_apart_is(case):
    tracker = _tracker(**({"limb_reach_m": 0.0} if case == "legs, check off" else {}))
    info = tracker.races.found(np.tile([2.0, 2.0, 0.7], (5, 1)), 0.0, tracker.rng, tracker.sigma)
    # the sitter walked to the chair; a race that has not walked may be on a ghost, and what joins it may be
    # its person getting up out of it: in doubt, published
    info.confirmed, info.walked = True, case != "legs of a race that has not walked"
    frames = _masks(tracker, [SITTER, OTHER if case == "someone else" else LEGS])
    far = []
    for i in range(30):  # 2 s: explorers land everywhere on the masks many times over
        out = tracker.step(0.1 + i / 15, frames)
        far += [tr.id for tr in out.tracks if tr.id != info.id and np.hypot(tr.x - 3.0, tr.y - 2.0) < 0.5]
    assert info in tracker.races.info, "the sitter's race died"
    if case == "legs":
        assert not far, f"tracks {sorted(set(far))} published on the sitter's legs"
    else:  # someone else is published, and so are the legs without the check or beside a race that has not walked
        assert far, f"no track published ({case})"
