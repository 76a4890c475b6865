"""The map's static part: outline, furniture, zones and cameras from the site file."""
import numpy as np
import pytest

from alarm.streams import EXAMPLE, example_dict
from services.common.config import ConfigError, site_from_dict
from services.dashboard.layout import site_layout

from .conftest import FURNITURE


def test_layout_has_each_rooms_outline_zones_furniture_and_where_its_cameras_hang():
    data = example_dict()
    data["rooms"][0]["furniture"] = FURNITURE
    site = site_from_dict(data, "site.yaml", EXAMPLE.parent)
    layout = site_layout(site, trail_s=30.0, height_s=60.0)
    living, bedroom = layout["rooms"]
    assert living["bounds"] == {"min": [0.0, 0.0, 0.0], "max": [5.0, 4.0, 2.6]}
    assert [f["id"] for f in living["furniture"]] == ["sofa", "table"] and bedroom["furniture"] == []
    assert {z["id"]: z["kind"] for z in living["zones"]} == {"sofa": "rest", "front-door": "risky", "hall": "door"}
    assert living["floor_height_m"] == 0.45
    for cam in living["cameras"]:
        x, y, z = cam["position"]
        assert 0 <= x <= 5.0 and 0 <= y <= 4.0 and 1.5 < z < 2.6  # high in a corner
        # it looks into the room: a step along its direction goes towards the middle
        to_middle = np.array([2.5 - x, 2.0 - y])
        assert np.dot(cam["direction"], to_middle) > 0.5 * np.linalg.norm(to_middle)
        assert abs(np.hypot(*cam["direction"]) - 1.0) < 1e-3


@pytest.mark.parametrize("furniture, message", [
    ([{"id": "sofa", "min": [2.0, 1.0], "max": [1.0, 2.0]}], "min must be below max"),
    ([{"id": "sofa", "min": [0.0, 0.0], "max": [1.0, 1.0], "colour": "red"}], "colour"),
    ([{"id": "bad id", "min": [0.0, 0.0], "max": [1.0, 1.0]}], "id"),
])
def test_bad_furniture_in_the_site_file_is_an_error_naming_where(furniture, message):
    data = example_dict()
    data["rooms"][1]["furniture"] = furniture
    with pytest.raises(ConfigError) as err:
        site_from_dict(data, "site.yaml", EXAMPLE.parent)
    text = str(err.value)
    assert "rooms.1.furniture.0" in text or "rooms[1].furniture[0]" in text, text
    assert message in text
