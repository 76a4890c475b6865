import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from helpers.procs import Router, free_port  # noqa: E402


@pytest.fixture
def router():
    """A real Zenoh router (eldercare router = the zenoh router code) on a free loopback port."""
    r = Router(free_port())
    r.start()
    yield r
    r.stop()
