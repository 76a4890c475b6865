import pytest

from services.sim.scenario import scenario_from_dict


def living_room(**overrides) -> dict:
    """A small scenario document: a 6 x 4 room, one camera per corner by default, nobody in it."""
    doc = {
        "name": "test-room",
        "duration_s": 4.0,
        "fps": 15,
        "room": {"size": [6.0, 4.0, 2.7], "doors": [{"id": "hall", "wall": "south", "at": 5.0}]},
        "people": [],
    }
    doc.update(overrides)
    return doc


@pytest.fixture
def make_scenario():
    def make(**overrides):
        return scenario_from_dict(living_room(**overrides))
    return make
