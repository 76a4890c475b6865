import pytest
import yaml

from alarm.conftest import peer  # noqa: F401  (the test's own bus session: it plays trackers, cameras, services)
from alarm.streams import example_dict
from helpers.procs import free_port
from services.common.config import load_site

TOKEN = "dashboard-test-token-4f1c-0123456789abcdef"
FURNITURE = [{"id": "sofa", "kind": "sofa", "min": [0.4, 3.05], "max": [2.4, 3.95]},
             {"id": "table", "kind": "table", "min": [2.6, 0.5], "max": [3.8, 1.3]}]


@pytest.fixture
def site(tmp_path, router, monkeypatch):
    """The example site on the test router: furniture in the living room, a 3 s fall dwell, a free alarm port, an API token."""
    monkeypatch.setenv("ELDERCARE_API_TOKEN", TOKEN)
    monkeypatch.setenv("ELDERCARE_SECRETS_DIR", str(tmp_path / "no-secrets"))
    data = example_dict()
    data["bus"] = router.bus_section()
    data["storage"] = {"data_dir": str(tmp_path / "data")}
    data["services"]["alarm"] = {"host": "127.0.0.1", "port": free_port()}
    data["rules"]["fall"]["dwell_s"] = 3.0
    data["rooms"][0]["furniture"] = FURNITURE
    path = tmp_path / "site.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_site(path)

