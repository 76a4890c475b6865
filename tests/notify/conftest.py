"""Site files and helpers for the notify tests: the example site with fast escalation settings."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from services.common.config import site_from_dict
from services.common.schema import AlarmEvent

EXAMPLE = Path(__file__).resolve().parents[2] / "deploy" / "examples" / "site.yaml"
DAUGHTER, NEIGHBOUR = "+34600111222", "+34600333444"


def site_data(tmp_path: Path, **notify) -> dict:
    data = yaml.safe_load(EXAMPLE.read_text())
    data["storage"] = {"data_dir": str(tmp_path / "data")}
    data["contacts"] = [
        {"id": "daughter", "name": "Ana", "phone": DAUGHTER, "language": "es", "channels": ["sms", "call"]},
        {"id": "neighbour", "name": "Luis", "phone": NEIGHBOUR, "language": "en", "channels": ["sms"]},
    ]
    data["escalation"] = {"step_timeout_s": 3.0, "max_rounds": 2}
    data["notify"] = {"twilio_from": "+15005550006", "resident": "Rosa", "retry_initial_s": 0.2, "retry_max_s": 2.0, "request_timeout_s": 1.0,
                      **notify}
    return data


def make_site(data: dict):
    return site_from_dict(data, "test-site", EXAMPLE.parent)


def write_site(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "site.yaml"
    path.write_text(yaml.safe_dump(data))
    # calibration files are relative to the site file
    (tmp_path / "calibration").mkdir(exist_ok=True)
    for f in (EXAMPLE.parent / "calibration").iterdir():
        (tmp_path / "calibration" / f.name).write_text(f.read_text())
    return path


def fall(state: str, alarm_id: str = "fall-1", **kw) -> AlarmEvent:
    base = dict(alarm_id=alarm_id, room="living", kind="fall", state=state, x=2.0, y=1.5, z=0.1,
                started_ns=1_700_000_000_000_000_000, person="Rosa")
    return AlarmEvent(**{**base, **kw})


@pytest.fixture
def no_secrets(monkeypatch, tmp_path):
    """No secret from the machine running the tests leaks in."""
    for name in ("TWILIO_ACCOUNT_SID", "TWILIO_AUTH_TOKEN"):
        monkeypatch.delenv(name, raising=False)
    for name in ("twilio_account_sid", "twilio_auth_token", "api_token", "webhook_secret"):
        monkeypatch.delenv(f"ELDERCARE_{name.upper()}", raising=False)
        monkeypatch.delenv(f"ELDERCARE_{name.upper()}_FILE", raising=False)
    monkeypatch.setenv("ELDERCARE_SECRETS_DIR", str(tmp_path / "no-secrets"))
    return monkeypatch


@pytest.fixture(scope="module")
def notify_router(tmp_path_factory):
    """One real Zenoh router for a whole test module (the services under test are fresh per test),
    with the example site's generated bus users and access control (helpers.secure_router)."""
    from helpers.secure_router import SecureRouter
    from services.common.config import load_site
    r = SecureRouter(load_site(EXAMPLE), tmp_path_factory.mktemp("bus"))
    r.start()
    yield r
    r.close()
