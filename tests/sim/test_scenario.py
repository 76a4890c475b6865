from pathlib import Path

import pytest

from services.sim.scenario import LIBRARY, ScenarioError, library, load_scenario, scenario_from_dict

from conftest import living_room

REQUIRED = ["walk", "sit-sofa-5min", "cross-2", "cross-3", "fall-forward", "fall-backward", "fall-sideways", "fall-behind-sofa",
            "crouch-pickup", "lie-bed", "lie-sofa", "fall-getup", "lights-off-on", "leave-room", "camera-failure", "night-ir",
            "empty-room-drift"]


def test_library_holds_the_required_scenarios():
    assert set(REQUIRED) <= set(library())
    assert len(library()) >= 12


@pytest.mark.parametrize("name", library())
def test_every_library_scenario_loads(name):
    s = load_scenario(name)
    assert s.name == name and s.duration_s > 0 and s.fps == 15
    assert s.camera_ids and s.bounds.max == s.room.size


def test_bare_name_and_path_load_the_same_file():
    a = load_scenario("fall-forward")
    b = load_scenario(LIBRARY / "fall-forward.yaml")
    assert a.model_dump() == b.model_dump()


def test_default_cameras_sit_in_the_upper_corners():
    s = scenario_from_dict(living_room())
    assert s.camera_ids == ["cam1", "cam2", "cam3", "cam4"]
    for c in s.cameras:
        assert c.position[2] == pytest.approx(2.4) and c.resolution == (320, 240) and 80 <= c.hfov <= 90


def _errors(doc) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(doc, "bad.yaml")
    assert isinstance(info.value, ValueError)
    assert "bad.yaml" in str(info.value)
    return info.value.errors


@pytest.mark.parametrize("patch, expected", [
    ({"room": {"size": [6, 4, 2.7], "furnitur": []}}, "room.furnitur: unknown key"),
    ({"fps": -1}, "fps:"),
    ({"people": [{"id": "p", "start": {"at": [1, 1]}, "actions": [{"jump": {}}]}]}, "people[0].actions[0].jump: unknown key"),
    ({"people": [{"id": "p", "start": {"at": [1, 1]}, "actions": [{"walk": {"to": [1, 2], "speed": 9}}]}]}, "people[0].actions[0].walk.speed"),
    ({"people": [{"id": "p", "start": {"at": [1, 1]}, "actions": [{"walk": {"to": [9, 2]}}]}]}, "people[0].actions[0].walk.to: (9.00, 2.00) is not inside the room"),
    ({"people": [{"id": "p", "start": {"at": [1, 1]}, "actions": [{"sit": {"on": "sofa"}}]}]}, "people[0].actions[0].sit.on: no furniture 'sofa'"),
    ({"people": [{"id": "p", "start": {"at": [1, 1]}, "actions": ["get_up"]}]}, "people[0].actions[0].get_up: get_up needs the person on_floor, but they are standing"),
    ({"people": [{"id": "p", "actions": [{"walk": {"to": [2, 2]}}]}]}, "people[0].start: give a start position or begin the actions with enter"),
    ({"people": [{"id": "p", "shirt": "plaid", "start": {"at": [1, 1]}}]}, "people[0].shirt: unknown colour 'plaid'"),
    ({"people": [{"id": "p", "start": {"at": [1, 1]}, "actions": [{"stand": 1, "walk": {"to": [2, 2]}}]}]}, "people[0].actions[0]: an action has exactly one key"),
    ({"cameras": [{"id": "c1", "position": [1, 1, 2]}]}, "cameras[0]: give position and look_at"),
    ({"cameras": [{"id": "c1", "position": [1, 1, 3.5], "look_at": [3, 2, 1]}]}, "cameras[0].position"),
])
def test_bad_scenarios_name_the_path_of_the_bad_key(patch, expected):
    errors = _errors(living_room(**patch))
    assert any(e.startswith(expected) for e in errors), errors


def test_missing_file_and_yaml_errors_name_the_file(tmp_path: Path):
    with pytest.raises(ScenarioError, match="no-such-scenario"):
        load_scenario("no-such-scenario")
    bad = tmp_path / "broken.yaml"
    bad.write_text("duration_s: [1,\n")
    with pytest.raises(ScenarioError, match="broken.yaml") as info:
        load_scenario(bad)
    assert "YAML syntax error at line" in info.value.errors[0]


def test_yaml_on_key_and_shorthands_are_understood(tmp_path: Path):
    f = tmp_path / "s.yaml"
    f.write_text("""
duration_s: 10
room:
  size: [5, 4, 2.6]
  furniture: [{id: sofa, kind: sofa, min: [0.5, 3, 0], max: [2.5, 3.9, 0.45], back: north}]
people:
  - id: p
    shirt: "#ff8000"
    start: {at: [1.5, 2.4], heading: 90}
    actions:
      - sit: {on: sofa, duration: 2}
      - stand_up
      - stand: 1.5
""")
    s = load_scenario(f)
    assert s.name == "s"
    assert s.people[0].actions[0].sit.on == "sofa"
    assert s.people[0].actions[2].stand.duration == 1.5
    assert s.people[0].shirt == (255, 128, 0)
