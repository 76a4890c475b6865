"""Site files for capture tests: one room, one camera whose source the test chooses."""
import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.common.config import site_from_dict  # noqa: E402

CALIBRATION = {"image_size": [320, 240], "K": [[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]], "dist": [],
               "rvec": [2.0, -0.9, 0.4], "tvec": [0.0, 1.8, 1.4]}
FAST = {"stall_timeout_s": 1.0, "reconnect_backoff_s": [0.2, 0.5], "open_timeout_s": 1.0, "bootstrap_s": 0.5}


def site_dict(source: str, bus: dict, **camera) -> dict:
    cam = {"id": "cam1", "source": source, "calibration": CALIBRATION, "capture": dict(FAST), **camera}
    return {"site": "test", "bus": bus,
            "rooms": [{"id": "living", "bounds": {"min": [0, 0, 0], "max": [6, 4, 2.7]}, "cameras": [cam]}]}


@pytest.fixture
def bus_site(tmp_path):
    """The capture tests' site (the camera's source does not change who may say what on the bus)."""
    return site_from_dict(site_dict("sim://walk", {}), "capture test site", tmp_path)


@pytest.fixture
def make_site(tmp_path, router):
    """The test site on the test router (the capture speaks as its own bus user); returns (site, path)."""
    def make(source: str, **camera):
        data = site_dict(source, router.bus_section(), **camera)
        path = tmp_path / "site.yaml"
        path.write_text(yaml.safe_dump(data))
        return site_from_dict(data, str(path), tmp_path), path
    return make
