"""The MMS map is drawn from the site's geometry and the alarm's coordinates, nothing else."""
import inspect
from pathlib import Path

import cv2
import numpy as np

from services.common.config import load_site
from services.notify import maps

EXAMPLE = Path(__file__).resolve().parents[2] / "deploy" / "examples" / "site.yaml"


def test_the_map_depends_only_on_the_room_and_the_position():
    room = load_site(EXAMPLE).room("living")
    assert list(inspect.signature(maps.draw_map).parameters) == ["room", "x", "y"]
    a, b = maps.draw_map(room, 2.0, 1.5), maps.draw_map(room, 2.0, 1.5)
    assert a == b  # deterministic: no frame, no clock
    img = cv2.imdecode(np.frombuffer(a, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None and img.shape[2] == 3
    assert maps.draw_map(room, 4.0, 3.0) != a  # the dot moves with the position
