"""The bench's restart rows (``SCENARIO@S``) start a library scene with someone already in the room."""
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import accuracy as harness  # noqa: E402
from services.sim.scenario import library  # noqa: E402
from services.sim.world import Simulation  # noqa: E402


def test_a_restart_name_is_a_scene_and_a_start_time():
    assert harness.restart_of("lie-bed@20") == ("lie-bed", 20.0)
    assert harness.restart_of("walk") == ("walk", 0.0)


@pytest.mark.parametrize("name", harness.RESTARTS)
def test_every_restart_row_starts_with_someone_in_the_room_who_later_moves(name):
    base, start = harness.restart_of(name)
    assert base in library() and name in harness.library("quick")
    sim = Simulation(base, seed=0)
    i = int(round(start * sim.fps))
    assert 0 < start < sim.scenario.duration_s
    there = [p for p in sim.truth(i).to_dict()["people"] if p.get("in_room", True)]
    assert there, f"{name}: nobody in the room at {start} s"
    later = sim.truth(sim.frame_count() - 1).to_dict()["people"]
    moved = max(abs(a - b) for p, q in zip(there, later) for a, b in zip(p["torso"], q["torso"]))
    assert moved > 0.3, f"{name}: nobody leaves the place they were in at the restart"
