import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from helpers.secure_router import SecureRouter  # noqa: E402
from services.common.config import load_site  # noqa: E402

EXAMPLE = ROOT / "deploy" / "examples" / "site.yaml"


def pytest_collection_modifyitems(config, items):
    """``make test`` runs the suite on every core (pytest-xdist, ``--dist loadgroup``): the tests of
    one file go to one worker, in file order (its module fixtures, routers, services, brokers, start
    once); all of tests/docker goes to one worker (one image build; its stacks publish host ports)."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            path = Path(str(item.fspath)).resolve()
            rel = path.relative_to(ROOT / "tests") if path.is_relative_to(ROOT / "tests") else path
            item.add_marker(pytest.mark.xdist_group("docker" if rel.parts[0] == "docker" else rel.as_posix()))


@pytest.fixture
def bus_site():
    """The site whose generated bus users and access control the test router runs: the example site
    (grandma-flat); a test directory whose sites differ overrides this fixture."""
    return load_site(EXAMPLE)


@pytest.fixture
def router(bus_site, tmp_path_factory):
    """A real Zenoh router on a free loopback port, with the authentication and access control that
    ``eldercare deploy bus-secrets`` generates for ``bus_site`` (helpers.secure_router)."""
    r = SecureRouter(bus_site, tmp_path_factory.mktemp("bus"))
    r.start()
    yield r
    r.close()
