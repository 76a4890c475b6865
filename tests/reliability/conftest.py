"""Shared pieces of the reliability tests: the example site, the fuzzing budget."""
from __future__ import annotations

import os
import resource
import threading
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, settings

from helpers.procs import eldercare, free_port, stop
from services.common.config import site_from_dict

EXAMPLE = Path(__file__).resolve().parents[2] / "deploy" / "examples" / "site.yaml"
TOKEN = "reliability-test-token-0123456789abcdef"

# ``make test``: a bounded run; ``make fuzz`` sets ELDERCARE_FUZZ_EXAMPLES for a long one.
FUZZ = settings(max_examples=int(os.environ.get("ELDERCARE_FUZZ_EXAMPLES", "150")), deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large])


def site_dict(data_dir: Path, **reliability) -> dict:
    data = yaml.safe_load(EXAMPLE.read_text())
    data["storage"] = {"data_dir": str(data_dir)}
    data["bus"] = {"mode": "peer", "connect": [], "listen": []}
    if reliability:
        data["reliability"] = reliability
    return data


def make_site(data: dict):
    return site_from_dict(data, "reliability-test", EXAMPLE.parent)


def service_site(tmp_path: Path, router, dwell_s: float = 3.0, notify: dict | None = None, rules: dict | None = None,
                 **reliability) -> Path:
    """A site file for services on the test router: free ports, data in tmp_path, absolute calibration
    paths, SMS-only contacts (dry-run unless Twilio credentials are set: no traffic leaves 127.0.0.1)."""
    data = site_dict(tmp_path / "data", **reliability)
    for room in data["rooms"]:
        for cam in room["cameras"]:
            if cam["calibration"].get("file"):
                cam["calibration"]["file"] = str(EXAMPLE.parent / cam["calibration"]["file"])
    data["bus"] = router.bus_section()
    data["services"] = {"alarm": {"host": "127.0.0.1", "port": free_port()}, "notify": {"host": "127.0.0.1", "port": free_port()}}
    data["rules"]["fall"]["dwell_s"] = dwell_s
    data["rules"].update(rules or {})
    data["contacts"] = [{"id": "daughter", "name": "Ana", "phone": "+34600111222", "language": "en", "channels": ["sms"]}]
    data["notify"] = {"twilio_from": "+15005550006", "alarm_api_url": f"http://127.0.0.1:{data['services']['alarm']['port']}",
                      "retry_initial_s": 0.2, "retry_max_s": 1.0, "request_timeout_s": 1.0, **(notify or {})}
    path = tmp_path / "site.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class Proc:
    """An ``eldercare`` service process whose output is drained into ``lines`` (a full pipe would block it)."""

    def __init__(self, *args: str, env: dict | None = None):
        self.proc = eldercare(*args, env=env or {})  # CPython ignores SIGXFSZ: a write over the limit fails with EFBIG
        self.lines: list[str] = []
        self.thread = threading.Thread(target=self._drain, daemon=True)
        self.thread.start()

    def _drain(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def output(self) -> str:
        return "".join(self.lines)

    def file_size_limit(self, soft: int) -> None:
        """RLIMIT_FSIZE of the running process: 0 = no regular file can grow (a full disk, for SQLite)."""
        resource.prlimit(self.proc.pid, resource.RLIMIT_FSIZE, (soft, resource.RLIM_INFINITY))

    def stop(self) -> None:
        stop(self.proc)
        self.thread.join(5)


@pytest.fixture
def service_env(monkeypatch, tmp_path):
    """No Twilio credentials or secrets of the machine; the test's strong API token."""
    for name in ("TWILIO_ACCOUNT_SID", "TWILIO_AUTH_TOKEN", "ELDERCARE_TWILIO_ACCOUNT_SID", "ELDERCARE_TWILIO_AUTH_TOKEN",
                 "ELDERCARE_WEBHOOK_SECRET", "ELDERCARE_API_TOKEN_FILE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("ELDERCARE_SECRETS_DIR", str(tmp_path / "no-secrets"))
    monkeypatch.setenv("ELDERCARE_API_TOKEN", TOKEN)
    return monkeypatch
